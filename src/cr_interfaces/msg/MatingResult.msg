# The outcome of one mating attempt, published by the IR link to its own robot.

std_msgs/Header header  # time the handshake ended
uint32 sequence         # handshake sequence number
bool success            # true when the link worked in both directions (a mating)
uint8 partner_id        # robot id of the partner
uint8[] partner_payload # the partner's learning meta-parameters received over IR (JSON, UTF-8)
string reason           # empty on success, else why it failed (timeout, ...)
