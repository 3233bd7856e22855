"""What observes a fleet: recordings, the bridge to Foxglove and the live view, the fleet picture, watch, trial logs."""
