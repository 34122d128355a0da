# One frame on the IR link between two Cyber Rodents: request, acknowledge, confirm.

uint8 REQUEST = 1      # sender -> receiver: "can you hear me?"
uint8 ACKNOWLEDGE = 2  # receiver -> sender: "yes, and can you hear me?"
uint8 CONFIRM = 3      # sender -> receiver: "yes": the link works in both directions

std_msgs/Header header  # time the frame was sent
uint8 from_id           # robot id of the transmitter
uint8 to_id             # robot id of the addressee
uint32 sequence         # handshake sequence number, increasing per attempt of the transmitter
uint8 kind              # REQUEST, ACKNOWLEDGE or CONFIRM
uint8[] payload         # the transmitter's learning meta-parameters (JSON, UTF-8)
uint32 checksum         # CRC-32 over from_id, to_id, sequence, kind and payload
