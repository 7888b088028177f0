"""The live side of the house: a real (or SITL) autopilot over MAVLink, fed by a skeleton stream.

Shaped like the simulated side (``stage.py``): a world that owns the clock and the devices, the
same Director, a recorder, and a log.

==========================  ==================================================================
``mavlink_connection.py``   one MAVLink link and the autopilots on it, by system id (a handler
                            per message type)
``mavlink.py``              the autopilot of one system id: its reports, setpoints, modes,
                            commands; ``hand_over``, the one way into external control
``flavours.py``             each autopilot family's modes (enums), take-off and safe actions
``signing.py``              MAVLink 2 signing with a key file
``px4_sitl.py``             a PX4 v1.16 SITL instance (SIH physics), started and stopped by its PID
``supervisor.py``           the phases and fail-safes: one table of condition -> action
``approach.py``             the way to the start pose, as a planner the Director flies
``devices.py``              the skeleton sensor and the autopilot link (geofence, gimbal, safe modes)
``world.py``                :class:`~dronecine.live.world.LiveWorld`: the clock and the devices; before
                            filming, take-off, the hand-over to external control and the approach
``flight.py``               :func:`~dronecine.live.flight.run_flight`: one flight, the vehicle left safe;
                            ``run_crew_flight``: several autopilots over one stream
``crew.py``                 a live crew: the drones' frames related by their GPS origins, the
                            board each drone is told of the others on
``flightlog.py``            the flight log: the typed step record, its writer and its reader
==========================  ==================================================================

The submodules are imported by name (``from dronecine.live.flight import run_flight``), so that
reading a flight log does not load the flight stack.
"""
