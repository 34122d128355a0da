# Wheel velocity command of a differential-drive Cyber Rodent (Table I pairs are (right, left)).

std_msgs/Header header  # stamp of the decision this command executes
float64 right           # m/s, right wheel ground speed, positive forward
float64 left            # m/s, left wheel ground speed, positive forward
bool watchdog           # true: a stop sent because no decision arrived for the watchdog timeout
