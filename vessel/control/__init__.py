"""Control of one follower: the controllers, the mode machine and the stack that dispatches between them.

- `vessel.control.base`     the `Controller` protocol and what a controller returns
- `vessel.control.table`    which controller runs in which mode and scheme (one line per controller)
- `vessel.control.stack`    `ControlStack`: mode machine, dispatch, observer, runtime checks
- `vessel.control.modes`    the mode machine (pure)
- `vessel.control.pid`      PID course keeping (eq 29-34, corrected)
- `vessel.control.smc`      the sliding-mode law (eq 35-47, corrected)
- `vessel.control.gains`    switching gains from the Table 2 box (eq 45-47)
- `vessel.control.planner`  the output trajectory planner (eq 26-28)
- `vessel.control.observer` the disturbance observer (eq 50, generalised)
"""
