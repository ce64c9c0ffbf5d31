# One input that changed the simulated world at a tick boundary, as quadsim records it in-stream
# (topic <node>/input_events, next to the commands of each vehicle's cmd topic). A re-simulation
# applies the recorded events and commands of a tick in recording order, then steps: a recording
# cut short (SIGKILL, a full disk) still holds every input up to its end.

# Back to the initial state: vehicle `vehicle`, or every vehicle (vehicle = -1)
uint8 RESET=0
# A teleport (Simulation Interfaces SetEntityState): the parts flagged set_*, in the world frame;
# the rest kept
uint8 SET_ENTITY_STATE=1
# A vehicle started in slot `vehicle` as `name`, at rest at position/orientation (SpawnEntity)
uint8 SPAWN=2
# Vehicle `vehicle` removed (DeleteEntity); its slot is never reused
uint8 DELETE=3
# Parameter changes, all or none (the node's runtime parameters)
uint8 PARAMETERS=4
# `count` commands that arrived but could not be decoded (rejected, counted)
uint8 UNDECODABLE=5

# The boundary: the stamp of tick `tick`, before the tick from `tick` to `tick` + 1 steps
builtin_interfaces/Time stamp
uint64 tick
uint8 kind
# The vehicle's slot (index in the node's vehicles, spawned ones included); -1: none, or all
int32 vehicle
# SPAWN: the vehicle's name
string name
bool set_position
bool set_orientation
bool set_velocity
bool set_angular_velocity
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
# [m/s], world frame
geometry_msgs/Vector3 velocity
# [rad/s], world frame
geometry_msgs/Vector3 angular_velocity
rcl_interfaces/Parameter[] parameters
uint64 count
