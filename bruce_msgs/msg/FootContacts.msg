# Boolean foot switches of the sensing feet (one at the toe, one at the heel of each foot).
std_msgs/Header header
bool left_toe
bool left_heel
bool right_toe
bool right_heel
