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

/// The primitive types of `ros2msg` definitions (and ROS 1's `time`, `duration`).
const PRIMITIVES: [&str; 19] = [
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring", "time", "duration", "octet", "char8",
];

/// One definition of a concatenated schema: `(type name, [(field type, field name)])`.
type Section<'a> = (&'a str, Vec<(&'a str, &'a str)>);

/// The fields of one `.msg` text, comments, constants and default values left out.
fn fields(text: &str) -> Vec<(&str, &str)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else { continue };
        if name.contains('=') || words.next().is_some_and(|w| w.starts_with('=')) {
            continue; // a constant
        }
        out.push((ty, name));
    }
    out
}

/// The sections of a concatenated definition: the top type, then each `MSG: pkg/Type` block.
fn sections<'a>(top: &'a str, text: &'a str) -> Vec<Section<'a>> {
    let mut out: Vec<Section<'a>> = Vec::new();
    let mut name = top;
    let mut start = 0;
    let mut pos = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim();
        if trimmed.len() >= 10 && trimmed.bytes().all(|b| b == b'=') {
            out.push((name, fields(&text[start..pos])));
            name = "";
            start = pos + line.len();
        } else if let Some(n) = trimmed.strip_prefix("MSG:").filter(|_| name.is_empty()) {
            name = n.trim();
            start = pos + line.len();
        }
        pos += line.len();
    }
    out.push((name, fields(&text[start..])));
    out
}

/// The last segment of a type name (`geometry_msgs/msg/Vector3` -> `Vector3`), array and
/// bound suffixes left on: the package is implied in `.msg` files.
fn short(ty: &str) -> &str {
    ty.rsplit('/').next().unwrap_or(ty)
}

/// Every primitive field of `ty`, depth first, as `path:type` lines: the layout a CDR reader
/// follows. Types are looked up in `own` (the log's sections), then in `fallback` (ours).
fn flatten(
    ty: &str,
    path: &str,
    own: &[Section<'_>],
    fallback: &[Section<'_>],
    depth: u32,
    out: &mut String,
) {
    let (base, suffix) = match ty.find('[') {
        Some(i) => (&ty[..i], &ty[i..]),
        None => (ty, ""),
    };
    let prim = base.split("<=").next().unwrap_or(base);
    if PRIMITIVES.contains(&prim) || depth > 16 {
        out.push_str(path);
        out.push(':');
        out.push_str(base);
        out.push_str(suffix);
        out.push('\n');
        return;
    }
    let wanted = short(base);
    let found = own
        .iter()
        .skip(1)
        .chain(fallback.iter().skip(1))
        .find(|(name, _)| short(name) == wanted)
        .map(|(_, f)| f);
    let Some(found) = found else {
        out.push_str(path);
        out.push_str(":?");
        out.push_str(ty);
        out.push('\n');
        return;
    };
    if !suffix.is_empty() {
        out.push_str(path);
        out.push(':');
        out.push_str(suffix);
        out.push('\n');
    }
    for (t, n) in found {
        flatten(t, &format!("{path}{suffix}.{n}"), own, fallback, depth + 1, out);
    }
}

/// The layout of a concatenated definition as text, one primitive field per line.
fn layout(top: &str, text: &str, fallback: &[Section<'_>]) -> String {
    let own = sections(top, text);
    let mut out = String::new();
    if let Some((_, f)) = own.first() {
        for (t, n) in f {
            flatten(t, n, &own, fallback, 0, &mut out);
        }
    }
    out
}

/// FNV-1a, 64 bits.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A log's schema whose layout differs from the one wsnav decodes for its type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayoutMismatch {
    /// Hash of the log's normalised layout.
    pub log_hash: u64,
    /// Hash of wsnav's.
    pub ours_hash: u64,
    /// The first field that differs: `(position, the log's field, wsnav's field)`, each as
    /// `path:type` (empty past the end).
    pub first_difference: (usize, String, String),
}

impl core::fmt::Display for LayoutMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let (i, log, ours) = &self.first_difference;
        let show = |s: &str| if s.is_empty() { "nothing".to_owned() } else { format!("'{s}'") };
        write!(
            f,
            "its schema's layout (hash {:016x}) is not the one wsnav decodes (hash {:016x}): field {} is {} in the log but {} in wsnav's definition",
            self.log_hash,
            self.ours_hash,
            i + 1,
            show(log),
            show(ours)
        )
    }
}

impl MessageType {
    /// Check a log's `ros2msg` schema text for this type against the layout the decoder reads:
    /// the fields, flattened depth first with their types (comments, blank lines, constants and
    /// default values left out; package prefixes ignored; dependencies missing from the text
    /// taken as the standard ones), hashed and compared. `None` when they agree or the log
    /// carries no text.
    pub fn layout_mismatch(self, schema_text: &str) -> Option<LayoutMismatch> {
        if schema_text.trim().is_empty() {
            return None;
        }
        let definition = self.definition();
        let ours_sections = sections(self.name(), &definition);
        let ours = layout(self.name(), &definition, &ours_sections);
        let log = layout(self.name(), schema_text, &ours_sections);
        let (log_hash, ours_hash) = (fnv1a(&log), fnv1a(&ours));
        if log_hash == ours_hash {
            return None;
        }
        let (a, b): (Vec<&str>, Vec<&str>) = (log.lines().collect(), ours.lines().collect());
        let i = (0..a.len().max(b.len())).find(|&i| a.get(i) != b.get(i)).unwrap_or(0);
        let at = |v: &[&str]| v.get(i).map_or_else(String::new, |s| (*s).to_owned());
        Some(LayoutMismatch { log_hash, ours_hash, first_difference: (i, at(&a), at(&b)) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_definitions_match_themselves_and_rosbag2_texts_with_comments() {
        for t in MessageType::ALL {
            assert_eq!(t.layout_mismatch(&t.definition()), None, "{t:?}");
        }
        // As rosbag2 stores it: the .msg with its comments, full package paths, blank lines.
        let commented = IMU_MSG.replace(
            "std_msgs/Header header\n",
            "# This is a message\nstd_msgs/msg/Header header # time\n\n",
        ) + "\n"
            + SEPARATOR
            + "\nMSG: std_msgs/Header\n# Standard metadata\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
            + SEPARATOR
            + "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
            + SEPARATOR
            + "\nMSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
            + SEPARATOR
            + "\nMSG: geometry_msgs/Vector3\n# a vector\nfloat64 x\nfloat64 y\nfloat64 z\n";
        assert_eq!(MessageType::Imu.layout_mismatch(&commented), None);
        // Without its dependencies: they are taken as the standard ones.
        assert_eq!(MessageType::Imu.layout_mismatch(IMU_MSG), None);
        assert_eq!(MessageType::NavSatFix.layout_mismatch(""), None);
    }

    #[test]
    fn another_field_order_is_a_mismatch_naming_both_fields() {
        let swapped = MessageType::Imu.definition().replace(
            "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\ngeometry_msgs/Vector3 linear_acceleration\n",
            "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] angular_velocity_covariance\n\ngeometry_msgs/Vector3 angular_velocity\n",
        );
        let m = MessageType::Imu.layout_mismatch(&swapped).expect("a mismatch");
        let text = m.to_string();
        assert!(text.contains("'linear_acceleration.x:float64' in the log"), "{text}");
        assert!(text.contains("'angular_velocity.x:float64' in wsnav's"), "{text}");
        // A dependency of another layout (a Vector3 of float32) too.
        let narrow = MessageType::Imu
            .definition()
            .replace("MSG: geometry_msgs/Vector3\nfloat64 x", "MSG: geometry_msgs/Vector3\nfloat32 x");
        assert!(MessageType::Imu.layout_mismatch(&narrow).is_some());
    }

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
