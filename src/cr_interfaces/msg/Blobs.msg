# All colour blobs extracted from one camera image.

std_msgs/Header header  # stamp and frame of the image the blobs come from
Blob[] blobs            # every blob found, in no particular order
