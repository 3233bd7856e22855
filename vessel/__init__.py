"""One vessel's science: the boat, its control, the analyses, and the field drivers.

Nothing in this package (outside `vessel.hw`) does I/O beyond reading a parameter file, and importing
it pulls in none of zenoh, msgpack, pyserial or matplotlib. Sub-packages, each with its own map:

- `vessel.model`    the boat as a physical system: Table 1-2, eq 1-11 and 3-5, control-point
                    geometry, the follow relation, the l-l and l-psi input-output models (eq 24-25)
- `vessel.control`  the controllers behind one seam (PID course keeping eq 29-34, sliding mode
                    eq 35-47 with its planner eq 26-28 and gains, the observer, station keeping),
                    the table that picks them, the mode machine and the stack
- `vessel.analysis` zero dynamics (eq 19-23, corrected) and disturbances (eq 48, 50)
- `vessel.hw`       the field drivers: servo switch card over serial, NMEA and INS navigation
- `vessel.errors`   the error tree of the whole project
"""
