# One colony robot's control step: the agent living in it, its energy, the events before the
# step, and the world's own look (cr_sim.colony.look: the nearest live robot and the nearest
# battery pack in its field of view, as the array engine has them) for the record -- the
# robot's learner acts on its vision's ColonySight of the step's camera image instead.
# Published by the colony simulator to the robot (<ns>/colony/view) with its camera image
# (<ns>/camera/image_raw) and its battery (<ns>/battery_state, sensor_msgs/BatteryState) of
# the same stamp.

std_msgs/Header header  # stamp: the step's time; frame_id: <ns>/camera (the step's image's)
uint64 step             # control step of the colony, from 0
uint32 agent            # the agent that lives in this robot (its id in the colony)
uint32 events           # how many ColonyEvents the simulator has sent this robot before this
                        # view: the robot acts on the view only once it has applied them all
float64 energy          # the robot's battery, [0, 1], as the world holds it (the float32 of
                        # its BatteryState would change the agent's decisions)
int32 robot_seen        # index of the robot seen (0 = /cr1), -1 for none
uint8 feature           # what is seen of it: 0 none, 1 LED, 2 face (cr_sim.camera)
float64 angle           # its normalized bearing, [-1, 1] over the field of view
float64 size            # its size state exp(-A / A0), (0, 1]
int32 battery_seen      # index of the battery pack seen, -1 for none
float64 battery_angle   # the pack's normalized bearing
float64 battery_size    # the pack's size state
