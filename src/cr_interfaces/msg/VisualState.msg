# The learner's observation (paper section III): the face if visible, else the LED, else none.

uint8 NONE = 0  # all visual information lost: no learning, hand-coded search
uint8 LED = 1   # the state describes the partner's LED
uint8 FACE = 2  # the state describes the partner's face

std_msgs/Header header  # stamp of the camera image this state was computed from
uint8 feature           # NONE, LED or FACE (the state type)
float64 angle           # normalized angle in [0, 1]: linear map of the bearing [-pi/2, pi/2]; NaN when NONE
float64 size            # normalized distance-like size in [0, 1]: exp(-area / a0); NaN when NONE
float64 bearing         # rad, raw bearing of the chosen blob, positive to the right; NaN when NONE
float64 area            # pixels, raw area of the chosen blob; NaN when NONE
