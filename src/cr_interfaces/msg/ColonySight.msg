# What a colony robot's vision found in one camera image (cr_vision.colony_sight): the robot
# it sees and the battery pack it sees, as the colony's learner takes them. Published by the
# robot's vision node (<ns>/colony/sight) for every image it accepts.

std_msgs/Header header  # the image's stamp and frame (<ns>/camera)
uint8 feature           # the robot seen: 0 none, 1 LED, 2 face (the paper's state, sec. III)
float64 angle           # its normalized bearing (cr_common.observation.normalized_angle);
                        # NaN when none
float64 size            # its size state exp(-A / A0), (0, 1]; NaN when none
bool battery_seen       # a battery pack is seen
float64 battery_angle   # the pack's normalized bearing; NaN when none
float64 battery_size    # the pack's size state; NaN when none
