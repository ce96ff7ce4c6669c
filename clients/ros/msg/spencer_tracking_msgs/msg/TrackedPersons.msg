# Message with all currently tracked persons 
#

std_msgs/Header              header      # Header containing timestamp etc. of this message
TrackedPerson[]     tracks      # All persons that are currently being tracked