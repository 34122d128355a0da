# One colour blob found by the vision core in a camera image.

uint8 LED = 1   # the partner's green LED (detection)
uint8 FACE = 2  # the partner's red face (positioning for mating)

uint8 kind          # LED or FACE
float64 bearing     # rad, bearing of the blob centroid seen from the camera; positive to the right
float64 area        # pixels, area of the connected component
float64 centroid_x  # pixels, image column of the centroid (0 = left edge)
float64 centroid_y  # pixels, image row of the centroid (0 = top edge)
