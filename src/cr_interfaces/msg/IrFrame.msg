# One frame on the IR link between two Cyber Rodents: request, acknowledge, confirm.
# The mac authenticates every other field (cr_ir_link.protocol): a frame is accepted only from
# a link holding the same per-experiment key, once per session of its transmitter.

uint8 REQUEST = 1      # sender -> receiver: "can you hear me?"
uint8 ACKNOWLEDGE = 2  # receiver -> sender: "yes, and can you hear me?"
uint8 CONFIRM = 3      # sender -> receiver: "yes": the link works in both directions

std_msgs/Header header  # stamp: the attempt stamp of the handshake (its step in lockstep)
uint8 from_id           # robot id of the transmitter
uint8 to_id             # robot id of the addressee
uint64 epoch            # session epoch of the transmitter: new and larger at each start of its
                        # ir_link (ns of wall clock since the Unix epoch when it started)
uint64 peer_epoch       # ACKNOWLEDGE, CONFIRM: the epoch of the frame this one answers (the
                        # addressee's session); 0 in a REQUEST
uint32 sequence         # handshake sequence number, from 1 per attempt of the sender in its
                        # session; an ACKNOWLEDGE or CONFIRM carries that of its REQUEST
uint8 kind              # REQUEST, ACKNOWLEDGE or CONFIRM
uint8[] payload         # the transmitter's learning meta-parameters (JSON, UTF-8); empty in a
                        # CONFIRM
uint8[32] mac           # HMAC-SHA256 with the experiment's key over from_id, to_id, epoch,
                        # peer_epoch, sequence, kind, header.stamp and payload (empty key: no
                        # authentication, an integrity check only)
