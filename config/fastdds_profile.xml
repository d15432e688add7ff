<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (rmw_fastrtps) profile of the fuzzy_q_ros graph; `fuzzy_q train`, `fuzzy_q bench` and the launch file
  point FASTRTPS_DEFAULT_PROFILES_FILE at it unless that variable (or FASTDDS_DEFAULT_PROFILES_FILE) is already set.

  Every topic of the graph is RELIABLE and KEEP_LAST, so a writer's history is full after `depth` samples; Fast DDS
  then piggybacks a heartbeat on every sample, and every reader answers each one with an ACKNACK: three extra thread
  wake-ups per message across the two processes, more CPU than the message itself at the lockstep rate. Without the
  piggyback, writers announce their state with the periodic heartbeat (every 100 ms while a reader has not
  acknowledged everything), so a lost sample is still repaired, within 100 ms. The ROS QoS of each topic
  (reliability, durability, history, depth) is unchanged: rmw_fastrtps lays it over this profile.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="fuzzy_q_ros_writer" is_default_profile="true">
    <qos>
      <disable_heartbeat_piggyback>true</disable_heartbeat_piggyback>
    </qos>
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
