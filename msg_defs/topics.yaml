# centauro_payload_walk topic contract: the one written source of every topic name, type, frame and rate.
# Code reads names from here through centauro_payload_walk.contract; nothing retypes a topic string.
# Frames follow REP 103/105: SI units, `world` is the fixed frame, x forward, z up.
# Keys are stable identifiers used in code; `name` is the resolved ROS topic.
topics:
  clock:
    name: /clock
    type: rosgraph_msgs/msg/Clock
    publisher: sim_bridge
    rate_hz: 200
    fields: {clock: "simulation time, advanced once per control tick"}
  joint_states:
    name: /joint_states
    type: sensor_msgs/msg/JointState
    publisher: sim_bridge
    rate_hz: 200
    fields:
      name: the 39 actuated joints in robot_model.JOINT_NAMES order
      position: measured joint angle [rad]
      velocity: measured joint rate [rad/s]
      effort: measured joint torque = actuator torque (+ optional noise) [N m]
  robot_description:
    name: /robot_description
    type: std_msgs/msg/String
    publisher: sim_bridge
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    rate_hz: once (latched)
    fields: {data: "the URDF the simulator is built from (example-robot-data's CENTAURO), meshes as file:// URIs"}
  tf:
    name: /tf
    type: tf2_msgs/msg/TFMessage
    publisher: sim_bridge
    qos: {durability: volatile, reliability: reliable, depth: 100}
    rate_hz: tf_rate_hz (sim_bridge parameter, default 50; 0 = off)
    fields: {transforms: "world -> pelvis (ground truth) and parent link -> child link of the 39 revolute joints (nominal model at the measured joint angles), stamped with the sim time"}
  tf_static:
    name: /tf_static
    type: tf2_msgs/msg/TFMessage
    publisher: sim_bridge
    qos: {durability: transient_local, reliability: reliable, depth: 1}
    rate_hz: once (latched)
    fields: {transforms: "parent link -> child link of the URDF's 16 fixed joints (imu_link, contact_1..4, hands, cameras)"}
  imu:
    name: /imu/data
    type: sensor_msgs/msg/Imu
    frame: imu_link
    publisher: sim_bridge
    rate_hz: 200
    fields:
      orientation: world_R_imu as a quaternion (x, y, z, w)
      angular_velocity: "gyro, imu frame, mean over the 5 ms tick [rad/s]"
      linear_acceleration: "specific force, imu frame, mean over the 5 ms tick (reads +9.81 on z at rest) [m/s^2]"
  joint_command:
    name: /whole_body_controller/joint_command
    type: sensor_msgs/msg/JointState
    publisher: whole_body_controller
    subscriber: sim_bridge
    rate_hz: 200
    fields:
      header.stamp: the control tick the command is for (lockstep matches it to the sim tick)
      name: any subset of robot_model.JOINT_NAMES
      position: joint position reference [rad] (same length as name)
      velocity: joint velocity feed-forward [rad/s] (same length as name, or empty = zero)
  wbc_model_odom:
    name: /whole_body_controller/model_odom
    type: nav_msgs/msg/Odometry
    frame: world
    child_frame: pelvis
    publisher: whole_body_controller
    rate_hz: 100
    fields: {header.stamp: "the control tick (every second one, on the planner's 10 ms steps)", pose: "world_T_pelvis of the controller's model (what the IK assumes the robot is), after this tick's alignment with the measured stance feet; a controller restarted mid-walk publishes none until its model is placed on the robot", twist: "zero"}
  arm_reference:
    name: /whole_body_controller/arm_reference
    type: sensor_msgs/msg/JointState
    subscriber: whole_body_controller
    rate_hz: on change
    fields: {name: "arm joint names (j_arm1_*, j_arm2_*, torso_yaw)", position: "target arm pose [rad]"}
  cmd_vel:
    name: /cmd_vel
    type: geometry_msgs/msg/Twist
    subscriber: com_planner
    rate_hz: ">= 2 (stale after 0.5 s)"
    fields: {linear.x: "forward [m/s], body frame", linear.y: "left [m/s]", angular.z: "yaw rate [rad/s]"}
  gt_com:
    name: /sim/ground_truth/com
    type: geometry_msgs/msg/PointStamped
    frame: world
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {point: "true whole-body CoM including payload [m]"}
  gt_com_offset:
    name: /sim/ground_truth/com_offset
    type: geometry_msgs/msg/Vector3Stamped
    frame: world
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {vector: "true CoM offset: true CoM minus the nominal-model (payload-free) CoM at the true configuration [m]"}
  gt_payload_mass:
    name: /sim/ground_truth/payload_mass
    type: std_msgs/msg/Float64MultiArray
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {data: "[left hand payload, right hand payload] [kg]; total robot weight = (117.118 kg + sum) * 9.81"}
  gt_payload_location:
    name: /sim/ground_truth/payload_location
    type: geometry_msgs/msg/PointStamped
    frame: pelvis
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {point: "mass-weighted centre of the two hand payloads in the pelvis frame [m] (the hands' midpoint when both are empty)"}
  gt_cop:
    name: /sim/ground_truth/cop
    type: geometry_msgs/msg/PointStamped
    frame: world
    publisher: sim_bridge
    rate_hz: 200
    fields: {point: "true CoP/ZMP from foot contact forces (force-weighted contact points) [m]; not published when no foot touches"}
  gt_zmp:
    name: /sim/ground_truth/zmp
    type: geometry_msgs/msg/PointStamped
    frame: world
    publisher: sim_bridge
    rate_hz: 200
    fields: {point: "LIPM ZMP of the true motion (= centroidal moment pivot): where the line from the true CoM along the total ground reaction force meets the contact height, c_xy - (c_z - z_c) F_xy / F_z [m]. Unlike the CoP (inside the contacts by physics), it leaves the support polygon when the motion breaks the planner's ZMP model (angular momentum, tipping). Not published when no foot touches"}
  gt_support_polygon:
    name: /sim/ground_truth/support_polygon
    type: geometry_msgs/msg/PolygonStamped
    frame: world
    publisher: sim_bridge
    rate_hz: 200
    fields: {polygon: "counter-clockwise convex hull (xy) of the feet in contact, z = each vertex's contact height"}
  gt_odom:
    name: /sim/ground_truth/odom
    type: nav_msgs/msg/Odometry
    frame: world
    child_frame: pelvis
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {pose: world_T_pelvis, twist: "pelvis twist (linear in world, angular in pelvis frame)"}
  gt_markers:
    name: /sim/ground_truth/markers
    type: visualization_msgs/msg/MarkerArray
    frame: world
    publisher: sim_bridge
    rate_hz: ground_truth_markers_rate_hz (sim_bridge parameter, default 10; 0 = off)
    fields: {markers: "evaluation only: true support polygon (ns ground_truth id 0), true CoM (1), its ground projection (2, 3), true ZMP (4, deleted while no foot touches)"}
  gt_contact_force_lf: &gt_force
    name: /sim/ground_truth/contact_forces/lf
    type: geometry_msgs/msg/WrenchStamped
    frame: world
    publisher: sim_bridge
    rate_hz: ground_truth_rate_hz (sim_bridge parameter, default 100; 0 = off)
    fields: {wrench.force: "ground reaction force on the foot, world frame [N]; torque unused (zero)"}
  gt_contact_force_rf: {<<: *gt_force, name: /sim/ground_truth/contact_forces/rf}
  gt_contact_force_lh: {<<: *gt_force, name: /sim/ground_truth/contact_forces/lh}
  gt_contact_force_rh: {<<: *gt_force, name: /sim/ground_truth/contact_forces/rh}
  gt_non_foot_contacts:
    name: /sim/ground_truth/non_foot_contacts
    type: std_msgs/msg/UInt32
    publisher: sim_bridge
    rate_hz: 200
    fields: {data: "number of contacts between the ground/terrain and any robot geometry other than a foot (0 when walking)"}
  est_com:
    name: /com_estimator/com
    type: geometry_msgs/msg/PointStamped
    frame: world
    publisher: com_estimator
    rate_hz: 100
    fields: {point: "estimated true CoM c_hat + c_e_hat (xy); z = nominal CoM height [m]"}
  est_com_offset:
    name: /com_estimator/com_offset
    type: geometry_msgs/msg/Vector3Stamped
    frame: world
    publisher: com_estimator
    rate_hz: 100
    fields: {vector: "estimated CoM offset c_e_hat (x, y; z = 0) [m]"}
  est_com_velocity:
    name: /com_estimator/com_velocity
    type: geometry_msgs/msg/Vector3Stamped
    frame: world
    publisher: com_estimator
    rate_hz: 100
    fields: {vector: "estimated CoM velocity (x, y; z = 0) [m/s]"}
  est_cop:
    name: /com_estimator/cop
    type: geometry_msgs/msg/PointStamped
    frame: world
    publisher: com_estimator
    rate_hz: 100
    fields: {point: "CoP from estimated contact forces (force-weighted mean of stance feet) [m]"}
  est_contact_force_lf: &est_force
    name: /com_estimator/contact_forces/lf
    type: geometry_msgs/msg/WrenchStamped
    frame: world
    publisher: com_estimator
    rate_hz: 100
    fields: {wrench.force: "estimated ground reaction force, eq. (9), world frame [N]; zero when the foot is not in stance"}
  est_contact_force_rf: {<<: *est_force, name: /com_estimator/contact_forces/rf}
  est_contact_force_lh: {<<: *est_force, name: /com_estimator/contact_forces/lh}
  est_contact_force_rh: {<<: *est_force, name: /com_estimator/contact_forces/rh}
  est_base_odom:
    name: /com_estimator/base_odom
    type: nav_msgs/msg/Odometry
    frame: world
    child_frame: pelvis
    publisher: com_estimator
    rate_hz: 100
    fields: {pose: "world_T_pelvis from IMU orientation + stance-leg odometry", twist: "pelvis velocity: linear in world (stance-leg kinematics), angular in pelvis frame (gyro)"}
  est_payload_mass:
    name: /com_estimator/payload/mass
    type: geometry_msgs/msg/InertiaStamped
    frame: pelvis
    publisher: com_estimator
    rate_hz: 100
    fields:
      inertia.m: "identified total payload mass [kg], >= 0: mean over payload_window_s (3 s) of sum f_z / g - M since the last detected change; M = 117.1 kg nominal model"
      inertia.com: "identified payload centre in the pelvis frame [m], the same point as payload/location"
      inertia.ixx..izz: "zero: a point mass, its inertia is not identified"
  est_payload_location:
    name: /com_estimator/payload/location
    type: geometry_msgs/msg/PointStamped
    frame: pelvis
    publisher: com_estimator
    rate_hz: 100
    fields: {point: "identified payload centre in the pelvis frame [m]: x, y = nominal CoM + (M + m) / m * c_e (window means, horizontal heading frame); z is not observable from a horizontal CoM offset and is the hands' height weighted by the left/right split"}
  est_payload_hands:
    name: /com_estimator/payload/hands
    type: std_msgs/msg/Float64MultiArray
    publisher: com_estimator
    rate_hz: 100
    fields: {data: "[left hand, right hand] payload [kg] (same layout as /sim/ground_truth/payload_mass): non-negative least squares of m_L + m_R = m and the first-moment rows m_L (h_L - c_n - c_e) + m_R (h_R - c_n - c_e) = M c_e (x, y), with the hands h_L, h_R of the nominal model as the candidate locations; layout.dim[0].label = 'left,right'"}
  est_payload_confidence:
    name: /com_estimator/payload/confidence
    type: std_msgs/msg/Float64MultiArray
    publisher: com_estimator
    rate_hz: 100
    fields: {data: "[mass, location] confidence in [0, 1]; 0 = not usable. mass = settled x quiet: settled = time since the last detected change (or start) / payload_window_s; quiet = 1 - standard error of the window mean (4 batch means) / payload_mass_tolerance_kg, low while walking or with noisy forces. location (also for hands) = mass confidence x (1 - sigma_p / payload_location_tolerance_m), sigma_p = (M + m) / m * payload_offset_std_m; 0 below payload_min_mass_kg. layout.dim[0].label = 'mass,location'"}
  planner_reference:
    name: /com_planner/reference
    type: trajectory_msgs/msg/MultiDOFJointTrajectory
    frame: world
    publisher: com_planner
    subscriber: whole_body_controller
    rate_hz: 100
    fields:
      joint_names: "[com, pelvis, foot_lf, foot_rf, foot_lh, foot_rh]"
      points[0].transforms: "com: nominal-model CoM position (translation; rotation identity); pelvis: world_R_pelvis (rotation; translation = planned pelvis xy, z = com height + d_z); foot_*: foot contact-point position"
      points[0].velocities: "linear velocity of each (pelvis: angular velocity) [m/s, rad/s]"
      points[0].accelerations: "linear acceleration of each [m/s^2]"
      points[0].time_from_start: "zero (the reference is for header.stamp)"
  planner_contacts:
    name: /com_planner/contacts
    type: std_msgs/msg/UInt8MultiArray
    publisher: com_planner
    rate_hz: 100
    fields: {data: "planned contact flag per foot in order lf, rf, lh, rh (1 = stance, 0 = swing); layout.dim[0].label = 'lf,rf,lh,rh'"}
  planner_plan:
    name: /com_planner/plan
    type: nav_msgs/msg/Path
    frame: world
    publisher: com_planner
    rate_hz: 10
    fields: {poses: "predicted nominal CoM over the horizon, one pose per step T (stamp = its time)"}
  planner_zmp_plan:
    name: /com_planner/zmp_plan
    type: nav_msgs/msg/Path
    frame: world
    publisher: com_planner
    rate_hz: 10
    fields: {poses: "predicted ZMP over the horizon, one pose per step T"}
  planner_support_polygon:
    name: /com_planner/support_polygon
    type: geometry_msgs/msg/PolygonStamped
    frame: world
    publisher: com_planner
    rate_hz: 100
    fields: {polygon: "planned support polygon (stance feet) now"}
  planner_markers:
    name: /com_planner/markers
    type: visualization_msgs/msg/MarkerArray
    frame: world
    publisher: com_planner
    rate_hz: 10
    fields: {markers: "support polygon, planned ZMP, CoM, footholds (for RViz / Foxglove)"}
  diagnostics:
    name: /diagnostics
    type: diagnostic_msgs/msg/DiagnosticArray
    publisher: every node
    rate_hz: 1
    fields: {status: "one DiagnosticStatus per node: loop timing (p50/p99/max ms), deadline misses, rejected inputs, solver status"}
services:
  sim_reset: {name: /sim_bridge/reset, type: std_srvs/srv/Trigger}
  estimator_reset: {name: /com_estimator/reset, type: std_srvs/srv/Trigger}
  # writes what the recorder has queued and puts its open chunk on disk: the bag is then readable up to now
  recorder_flush: {name: /bag_recorder/flush, type: std_srvs/srv/Trigger}
