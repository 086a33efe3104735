//! ROS 2 message definitions (`ros2msg` schema encoding) as rosbag2 stores them in MCAP: the
//! top type's .msg text, then each dependency (depth first, first use) after a separator line of
//! 80 `=` and a `MSG: pkg/Type` line.
//!
//! The texts are the field and constant lines of the Humble/Jazzy .msg files with the comments
//! left out (readers, including rosbag2, Foxglove and `mcap-ros2-support`, parse them the same).

/// Separator between the definitions of a concatenated `ros2msg` schema.
pub const SEPARATOR: &str =
    "================================================================================";

/// MCAP schema encoding of ROS 2 message definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP message encoding of ROS 2 messages.
pub const MESSAGE_ENCODING: &str = "cdr";

/// `builtin_interfaces/msg/Time`.
pub const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
/// `std_msgs/msg/Header`.
pub const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE_MSG: &str =
    "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
/// `sensor_msgs/msg/NavSatStatus`.
pub const NAV_SAT_STATUS_MSG: &str = "int8 STATUS_NO_FIX =  -1\nint8 STATUS_FIX =      0\n\
int8 STATUS_SBAS_FIX = 1\nint8 STATUS_GBAS_FIX = 2\n\nint8 status\n\n\
uint16 SERVICE_GPS =     1\nuint16 SERVICE_GLONASS = 2\nuint16 SERVICE_COMPASS = 4\n\
uint16 SERVICE_GALILEO = 8\n\nuint16 service\n";
/// `sensor_msgs/msg/NavSatFix`.
pub const NAV_SAT_FIX_MSG: &str = "std_msgs/Header header\n\nNavSatStatus status\n\n\
float64 latitude\n\nfloat64 longitude\n\nfloat64 altitude\n\nfloat64[9] position_covariance\n\n\
uint8 COVARIANCE_TYPE_UNKNOWN = 0\nuint8 COVARIANCE_TYPE_APPROXIMATED = 1\n\
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN = 2\nuint8 COVARIANCE_TYPE_KNOWN = 3\n\n\
uint8 position_covariance_type\n";
/// `geometry_msgs/msg/Vector3`.
pub const VECTOR3_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
/// `geometry_msgs/msg/Quaternion`.
pub const QUATERNION_MSG: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
/// `geometry_msgs/msg/Twist`.
pub const TWIST_MSG: &str = "Vector3  linear\nVector3  angular\n";
/// `geometry_msgs/msg/TwistWithCovariance`.
pub const TWIST_WITH_COVARIANCE_MSG: &str = "Twist twist\n\nfloat64[36] covariance\n";
/// `geometry_msgs/msg/TwistWithCovarianceStamped`.
pub const TWIST_WITH_COVARIANCE_STAMPED_MSG: &str = "std_msgs/Header header\nTwistWithCovariance twist\n";
/// `geometry_msgs/msg/TwistStamped`.
pub const TWIST_STAMPED_MSG: &str = "std_msgs/Header header\nTwist twist\n";
/// `sensor_msgs/msg/Imu`.
pub const IMU_MSG: &str = "std_msgs/Header header\n\ngeometry_msgs/Quaternion orientation\n\
float64[9] orientation_covariance\n\ngeometry_msgs/Vector3 angular_velocity\n\
float64[9] angular_velocity_covariance\n\ngeometry_msgs/Vector3 linear_acceleration\n\
float64[9] linear_acceleration_covariance\n";

/// `can_msgs/msg/Frame` (ros-industrial `ros_canopen`, as `ros2_socketcan` records it).
pub const CAN_FRAME_MSG: &str = "std_msgs/Header header\nuint32 id\nbool is_rtr\nbool is_extended\nbool is_error\nuint8 dlc\nuint8[8] data\n";

/// The ROS 2 message types wsnav reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MessageType {
    /// `sensor_msgs/msg/JointState`.
    JointState,
    /// `sensor_msgs/msg/NavSatFix`.
    NavSatFix,
    /// `geometry_msgs/msg/TwistWithCovarianceStamped`.
    TwistWithCovarianceStamped,
    /// `geometry_msgs/msg/TwistStamped`.
    TwistStamped,
    /// `sensor_msgs/msg/Imu`.
    Imu,
    /// `can_msgs/msg/Frame`: CAN frames, decoded through the `[can]` DBC mapping.
    CanFrame,
}

impl MessageType {
    /// All supported types.
    pub const ALL: [Self; 6] = [
        Self::JointState,
        Self::NavSatFix,
        Self::TwistWithCovarianceStamped,
        Self::TwistStamped,
        Self::Imu,
        Self::CanFrame,
    ];

    /// The schema name rosbag2 writes (`pkg/msg/Type`).
    pub fn name(self) -> &'static str {
        match self {
            Self::JointState => "sensor_msgs/msg/JointState",
            Self::NavSatFix => "sensor_msgs/msg/NavSatFix",
            Self::TwistWithCovarianceStamped => "geometry_msgs/msg/TwistWithCovarianceStamped",
            Self::TwistStamped => "geometry_msgs/msg/TwistStamped",
            Self::Imu => "sensor_msgs/msg/Imu",
            Self::CanFrame => "can_msgs/msg/Frame",
        }
    }

    /// The type of a schema name; accepts `pkg/msg/Type` and the ROS 1 style `pkg/Type`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| {
            let full = t.name();
            full == name || full.replacen("/msg/", "/", 1) == name
        })
    }

    /// The concatenated `ros2msg` definition (top type then dependencies), as rosbag2 writes it.
    pub fn definition(self) -> String {
        let (top, deps): (&str, &[(&str, &str)]) = match self {
            Self::JointState => {
                (JOINT_STATE_MSG, &[("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG)])
            }
            Self::NavSatFix => (
                NAV_SAT_FIX_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("sensor_msgs/NavSatStatus", NAV_SAT_STATUS_MSG),
                ],
            ),
            Self::TwistWithCovarianceStamped => (
                TWIST_WITH_COVARIANCE_STAMPED_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("geometry_msgs/TwistWithCovariance", TWIST_WITH_COVARIANCE_MSG),
                    ("geometry_msgs/Twist", TWIST_MSG),
                    ("geometry_msgs/Vector3", VECTOR3_MSG),
                ],
            ),
            Self::TwistStamped => (
                TWIST_STAMPED_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("geometry_msgs/Twist", TWIST_MSG),
                    ("geometry_msgs/Vector3", VECTOR3_MSG),
                ],
            ),
            Self::Imu => (
                IMU_MSG,
                &[
                    ("std_msgs/Header", HEADER_MSG),
                    ("builtin_interfaces/Time", TIME_MSG),
                    ("geometry_msgs/Quaternion", QUATERNION_MSG),
                    ("geometry_msgs/Vector3", VECTOR3_MSG),
                ],
            ),
            Self::CanFrame => {
                (CAN_FRAME_MSG, &[("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG)])
            }
        };
        let mut text = String::from(top);
        for (name, body) in deps {
            text.push('\n');
            text.push_str(SEPARATOR);
            text.push_str("\nMSG: ");
            text.push_str(name);
            text.push('\n');
            text.push_str(body);
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nav_sat_fix_lists_dependencies_in_rosbag2_order() {
        let text = MessageType::NavSatFix.definition();
        let msgs: Vec<&str> = text.lines().filter(|l| l.starts_with("MSG: ")).collect();
        assert_eq!(
            msgs,
            ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: sensor_msgs/NavSatStatus"]
        );
        assert!(text.starts_with("std_msgs/Header header\n"));
        assert!(text.contains(&format!("\n{SEPARATOR}\nMSG: std_msgs/Header\n")));
    }

    #[test]
    fn names_round_trip() {
        for t in MessageType::ALL {
            assert_eq!(MessageType::from_name(t.name()), Some(t));
        }
        assert_eq!(MessageType::from_name("sensor_msgs/Imu"), Some(MessageType::Imu));
        assert_eq!(MessageType::from_name("std_msgs/msg/String"), None);
    }
}
