//! `.msg` definitions of every type quadsim publishes or records, and the `ros2msg` schema text
//! that rosbag2 stores for each: the root definition, then each dependency once, after a line of
//! 80 `=` and `MSG: pkg/Type` (the form Foxglove and `mcap-ros2-support` parse).

/// One message type: its name `pkg/msg/Type`, its `.msg` text, the types it uses, and its
/// RIHS01 type hash on Jazzy, which a recording's channel carries as `topic_type_hash` (empty
/// only for types that are never a channel's own; the tests of `type_hash` recompute every other
/// one from `text`).
#[derive(Debug)]
pub struct MsgType {
    pub name: &'static str,
    pub text: &'static str,
    pub deps: &'static [&'static MsgType],
    pub hash: &'static str,
}

pub const TIME: MsgType = MsgType {
    name: "builtin_interfaces/msg/Time",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
    hash: "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
};

pub const HEADER: MsgType = MsgType {
    name: "std_msgs/msg/Header",
    text: "builtin_interfaces/Time stamp\nstring frame_id\n",
    deps: &[&TIME],
    hash: "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
};

pub const POINT: MsgType = MsgType {
    name: "geometry_msgs/msg/Point",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
    hash: "",
};

pub const VECTOR3: MsgType = MsgType {
    name: "geometry_msgs/msg/Vector3",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
    hash: "",
};

pub const QUATERNION: MsgType = MsgType {
    name: "geometry_msgs/msg/Quaternion",
    text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    deps: &[],
    hash: "",
};

pub const POSE: MsgType = MsgType {
    name: "geometry_msgs/msg/Pose",
    text: "Point position\nQuaternion orientation\n",
    deps: &[&POINT, &QUATERNION],
    hash: "",
};

pub const POSE_STAMPED: MsgType = MsgType {
    name: "geometry_msgs/msg/PoseStamped",
    text: "std_msgs/Header header\nPose pose\n",
    deps: &[&HEADER, &POSE],
    hash: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
};

pub const TWIST: MsgType = MsgType {
    name: "geometry_msgs/msg/Twist",
    text: "Vector3  linear\nVector3  angular\n",
    deps: &[&VECTOR3],
    hash: "",
};

pub const TWIST_STAMPED: MsgType = MsgType {
    name: "geometry_msgs/msg/TwistStamped",
    text: "std_msgs/Header header\nTwist twist\n",
    deps: &[&HEADER, &TWIST],
    hash: "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
};

pub const POSE_WITH_COVARIANCE: MsgType = MsgType {
    name: "geometry_msgs/msg/PoseWithCovariance",
    text: "Pose pose\nfloat64[36] covariance\n",
    deps: &[&POSE],
    hash: "",
};

pub const TWIST_WITH_COVARIANCE: MsgType = MsgType {
    name: "geometry_msgs/msg/TwistWithCovariance",
    text: "Twist twist\nfloat64[36] covariance\n",
    deps: &[&TWIST],
    hash: "",
};

pub const ODOMETRY: MsgType = MsgType {
    name: "nav_msgs/msg/Odometry",
    text: "std_msgs/Header header\nstring child_frame_id\n\
           geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    deps: &[&HEADER, &POSE_WITH_COVARIANCE, &TWIST_WITH_COVARIANCE],
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};

pub const IMU: MsgType = MsgType {
    name: "sensor_msgs/msg/Imu",
    text: "std_msgs/Header header\n\
           geometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n\
           geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\
           geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
    deps: &[&HEADER, &QUATERNION, &VECTOR3],
    hash: "RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b",
};

pub const TRANSFORM: MsgType = MsgType {
    name: "geometry_msgs/msg/Transform",
    text: "Vector3 translation\nQuaternion rotation\n",
    deps: &[&VECTOR3, &QUATERNION],
    hash: "",
};

pub const TRANSFORM_STAMPED: MsgType = MsgType {
    name: "geometry_msgs/msg/TransformStamped",
    text: "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    deps: &[&HEADER, &TRANSFORM],
    hash: "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
};

pub const TF_MESSAGE: MsgType = MsgType {
    name: "tf2_msgs/msg/TFMessage",
    text: "geometry_msgs/TransformStamped[] transforms\n",
    deps: &[&TRANSFORM_STAMPED],
    hash: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
};

pub const CLOCK: MsgType = MsgType {
    name: "rosgraph_msgs/msg/Clock",
    text: "builtin_interfaces/Time clock\n",
    deps: &[&TIME],
    hash: "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564",
};

pub const KEY_VALUE: MsgType = MsgType {
    name: "diagnostic_msgs/msg/KeyValue",
    text: "string key\nstring value\n",
    deps: &[],
    hash: "",
};

pub const DIAGNOSTIC_STATUS: MsgType = MsgType {
    name: "diagnostic_msgs/msg/DiagnosticStatus",
    text: "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\n\
           string message\nstring hardware_id\nKeyValue[] values\n",
    deps: &[&KEY_VALUE],
    hash: "",
};

pub const DIAGNOSTIC_ARRAY: MsgType = MsgType {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    text: "std_msgs/Header header\nDiagnosticStatus[] status\n",
    deps: &[&HEADER, &DIAGNOSTIC_STATUS],
    hash: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
};

pub const PARAMETER_VALUE: MsgType = MsgType {
    name: "rcl_interfaces/msg/ParameterValue",
    text: "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\n\
           string string_value\nbyte[] byte_array_value\nbool[] bool_array_value\n\
           int64[] integer_array_value\nfloat64[] double_array_value\n\
           string[] string_array_value\n",
    deps: &[],
    hash: "RIHS01_115fc089a387e23c7ecd3525c9189c379109119d6ab82e8dfbde0fdf6a7f9b68",
};

pub const PARAMETER: MsgType = MsgType {
    name: "rcl_interfaces/msg/Parameter",
    text: "string name\nParameterValue value\n",
    deps: &[&PARAMETER_VALUE],
    hash: "RIHS01_ddfe6442cffc462317adb5c92536a7b6dd55858c5c3e1e328165a6b73c2831af",
};

pub const PARAMETER_EVENT: MsgType = MsgType {
    name: "rcl_interfaces/msg/ParameterEvent",
    text: "builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\n\
           Parameter[] changed_parameters\nParameter[] deleted_parameters\n",
    deps: &[&TIME, &PARAMETER],
    hash: "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
};

/// `quadsim_msgs/msg/Command`: the text of `msg/msg/Command.msg` itself.
pub const COMMAND: MsgType = MsgType {
    name: "quadsim_msgs/msg/Command",
    text: include_str!("../../msg/msg/Command.msg"),
    deps: &[&HEADER],
    // As rosidl_generator_type_description (Jazzy) computes it from msg/msg/Command.msg; checked
    // by the tests of `type_hash`, which recompute it from `text`.
    hash: "RIHS01_cbd615bf61118ec517c59c9d6c7ffd960315240e63073227d31f1839bb8c81fc",
};

/// `quadsim_msgs/msg/InputEvent`: the text of `msg/msg/InputEvent.msg` itself, the type of
/// every recording's input stream.
pub const INPUT_EVENT: MsgType = MsgType {
    name: "quadsim_msgs/msg/InputEvent",
    text: include_str!("../../msg/msg/InputEvent.msg"),
    deps: &[&TIME, &POINT, &QUATERNION, &VECTOR3, &PARAMETER],
    // As the tests of `type_hash` compute it from `text` (and tests/python/test_msg_rosidl.py
    // checks it against rosidl's).
    hash: "RIHS01_2de271192eb3854cae4aaa489c2bcd919810a43600d7b1fcf9abd8c3818b92b0",
};

/// One service type: `pkg/srv/Type` and its RIHS01 hash on Jazzy (as the wheels' and msg/'s
/// `share/<pkg>/srv/<Type>.json` give it; tests/python/test_rclpy_jazzy.py checks them against
/// those files), which its request and reply endpoints announce.
pub const STRING: MsgType = MsgType {
    name: "std_msgs/msg/String",
    text: "string data\n",
    deps: &[],
    hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
};

pub const DURATION: MsgType = MsgType {
    name: "builtin_interfaces/msg/Duration",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
    hash: "",
};

pub const COLOR_RGBA: MsgType = MsgType {
    name: "std_msgs/msg/ColorRGBA",
    text: "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    deps: &[],
    hash: "",
};

pub const COMPRESSED_IMAGE: MsgType = MsgType {
    name: "sensor_msgs/msg/CompressedImage",
    text: "std_msgs/Header header\nstring format\nuint8[] data\n",
    deps: &[&HEADER],
    hash: "",
};

pub const UV_COORDINATE: MsgType = MsgType {
    name: "visualization_msgs/msg/UVCoordinate",
    text: "float32 u\nfloat32 v\n",
    deps: &[],
    hash: "",
};

pub const MESH_FILE: MsgType = MsgType {
    name: "visualization_msgs/msg/MeshFile",
    text: "string filename\nuint8[] data\n",
    deps: &[],
    hash: "",
};

pub const MARKER: MsgType = MsgType {
    name: "visualization_msgs/msg/Marker",
    text: "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
           int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
           int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n\
           int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
           std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
           geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
           builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
           std_msgs/ColorRGBA[] colors\nstring texture_resource\n\
           sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\n\
           string mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    deps: &[
        &HEADER,
        &POSE,
        &VECTOR3,
        &COLOR_RGBA,
        &DURATION,
        &POINT,
        &COMPRESSED_IMAGE,
        &UV_COORDINATE,
        &MESH_FILE,
    ],
    hash: "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0",
};

pub const MARKER_ARRAY: MsgType = MsgType {
    name: "visualization_msgs/msg/MarkerArray",
    text: "Marker[] markers\n",
    deps: &[&MARKER],
    hash: "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
};

/// Every type quadsim records as a channel's own.
pub const RECORDED: [&MsgType; 12] = [
    &POSE_STAMPED,
    &TWIST_STAMPED,
    &ODOMETRY,
    &IMU,
    &COMMAND,
    &TF_MESSAGE,
    &CLOCK,
    &DIAGNOSTIC_ARRAY,
    &PARAMETER_EVENT,
    &MARKER_ARRAY,
    &STRING,
    &INPUT_EVENT,
];

/// The message type of each of the node's topics (its row of [`super::outputs::OUTPUTS`]).
pub fn of(topic: crate::ros::topics::Topic) -> &'static MsgType {
    super::outputs::of(topic).ty
}

/// The recorded type named `name` (`pkg/msg/Type`).
pub fn by_name(name: &str) -> Option<&'static MsgType> {
    RECORDED.into_iter().find(|t| t.name == name)
}

#[derive(Debug)]
pub struct SrvType {
    pub name: &'static str,
    /// The service type's RIHS01 hash.
    pub hash: &'static str,
    /// Its `<Type>_Request` and `<Type>_Response` messages' hashes: what Jazzy's rmw announces
    /// on a service's request and reply endpoints.
    pub request: &'static str,
    pub response: &'static str,
}

/// (`pkg`, `kind`, `Type`) of a ROS type name `pkg/kind/Type` (`kind`: `msg`, `srv` or
/// `action`); a name without both slashes is a `msg` type of no package.
pub fn parts(name: &str) -> (&str, &str, &str) {
    match name
        .split_once('/')
        .map(|(p, rest)| (p, rest.split_once('/')))
    {
        Some((pkg, Some((kind, ty)))) => (pkg, kind, ty),
        _ => ("", "msg", name),
    }
}

/// `ID = "pkg/srv/Type", "RIHS01_<service>", "RIHS01_<request>", "RIHS01_<response>";` lines as
/// [`SrvType`] constants.
macro_rules! srv {
    ($($id:ident = $name:literal, $hash:literal, $req:literal, $resp:literal;)*) => {
        $(pub const $id: $crate::ros::schema::SrvType = $crate::ros::schema::SrvType {
            name: $name,
            hash: $hash,
            request: $req,
            response: $resp,
        };)*
    };
}
pub(crate) use srv;

srv! {
    TRIGGER = "std_srvs/srv/Trigger",
        "RIHS01_eeff2cd6fa5ad9d27cdf4dec64818317839b62f212a91e6b5304b634b2062c5f",
        "RIHS01_d010825374ce8918e72bfd826c82603e60f45419e932ea976f807b74a863a199",
        "RIHS01_2d946c21e2fc3f1e9ca6986a8191d85fcc70097a8bb7771a053564bc47009cdf";
    STEP = "quadsim_msgs/srv/Step",
        "RIHS01_ac496dd1931e7809a499767e08dc5b4076ffb6e0d1ab2b3143001ef3d910709c",
        "RIHS01_074b423c3e4e29fe535cd44ef6fe1dd5b2a66366268e90da064756aa134ce8a1",
        "RIHS01_53237385a243015cb657d676e6eaf1a62ff214a19bf874623fb4bab50895d6d7";
    DESCRIBE_PARAMETERS = "rcl_interfaces/srv/DescribeParameters",
        "RIHS01_845b484d71eb0673dae682f2e3ba3c4851a65a3dcfb97bddd82c5b57e91e4cff",
        "RIHS01_05dd1c2bc87dec2627105c8070d6f9725c781a4f2ab852975bf105462b82b644",
        "RIHS01_ad6747319613c6131589e062e095b469a46cc764f7d0f12a001a49e6cd893995";
    GET_PARAMETER_TYPES = "rcl_interfaces/srv/GetParameterTypes",
        "RIHS01_da199c878688b3e530bdfe3ca8f74cb9fa0c303101e980a9e8f260e25e1c80ca",
        "RIHS01_87d7ec5ef545d4daa289d500025d31fb2437bc8b8365ca367161c4dac4be33fd",
        "RIHS01_ac1335dce67c478e669434f6ac2fbff34fcd529580f272d3006785ba8b54e47f";
    GET_PARAMETERS = "rcl_interfaces/srv/GetParameters",
        "RIHS01_bf9803d5c74cf989a5de3e0c2e99444599a627c7ff75f97b8c05b01003675cbc",
        "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6",
        "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a";
    LIST_PARAMETERS = "rcl_interfaces/srv/ListParameters",
        "RIHS01_3e6062bfbb27bfb8730d4cef2558221f51a11646d78e7bb30a1e83afac3aad9d",
        "RIHS01_a1b0b5d6b967a5b8ac5bc8563c3ea678f349e312a6a4967227c5a96bc5ce38df",
        "RIHS01_31b937b82de3612426be79f231e386259f97e8dc843e3f2845288b4bfa296bdd";
    SET_PARAMETERS = "rcl_interfaces/srv/SetParameters",
        "RIHS01_56eed9a67e169f9cb6c1f987bc88f868c14a8fc9f743a263bc734c154015d7e0",
        "RIHS01_130d46386b7e84ea9ecf60608a4d83cbe5e5cb7c6cc5b712b7a4e3a6c254e932",
        "RIHS01_7a0e8140a0b8d98308fa81a5403a766e610af29a239caf54b7553227906fc266";
    SET_PARAMETERS_ATOMICALLY = "rcl_interfaces/srv/SetParametersAtomically",
        "RIHS01_0e192ef259c07fc3c07a13191d27002222e65e00ccec653ca05e856f79285fcd",
        "RIHS01_db0bd950ed5ed867a0e90b225e44dea382d762c0762ff3e0ee842190042a59e5",
        "RIHS01_31b1a38c5b0b9d893ee24da45f69638f4561c78461d82d52750f429b534502b8";
}

/// An endpoint's USER_DATA as Jazzy's rmw writes it (rmw_dds_common's
/// `encode_type_hash_for_user_data_qos`): `typehash=<RIHS01_...>;`.
pub fn type_hash_user_data(hash: &str) -> Vec<u8> {
    format!("typehash={hash};").into_bytes()
}

impl MsgType {
    /// `pkg/Type`, the short form used after `MSG:` in a schema.
    pub fn short_name(&self) -> String {
        self.name.replacen("/msg/", "/", 1)
    }

    /// The DDS type name rmw uses: `pkg::msg::dds_::Type_`.
    pub fn dds_name(&self) -> String {
        let (pkg, ty) = self
            .name
            .split_once("/msg/")
            .expect("names are pkg/msg/Type");
        format!("{pkg}::msg::dds_::{ty}_")
    }

    /// The rosbag2 `ros2msg` schema text, built as rosbag2 builds it: this definition, then
    /// each dependency once, depth first, dependencies of a type in sorted order.
    pub fn schema_text(&self) -> String {
        fn visit<'a>(t: &'a MsgType, seen: &mut Vec<&'a str>, out: &mut String) {
            let mut deps: Vec<&MsgType> = t.deps.to_vec();
            deps.sort_by_key(|d| d.name);
            for d in deps {
                if seen.contains(&d.name) {
                    continue;
                }
                seen.push(d.name);
                out.push('\n');
                out.push_str(&"=".repeat(80));
                out.push_str("\nMSG: ");
                out.push_str(&d.short_name());
                out.push('\n');
                out.push_str(d.text);
                visit(d, seen, out);
            }
        }
        let mut out = self.text.to_string();
        visit(self, &mut vec![self.name], &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_lists_each_dependency_once_with_short_names() {
        let s = ODOMETRY.schema_text();
        assert!(s.starts_with("std_msgs/Header header\n"));
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ] {
            let marker = format!("\nMSG: {dep}\n");
            assert_eq!(s.matches(&marker).count(), 1, "{dep} in\n{s}");
        }
        assert!(!s.contains("MSG: geometry_msgs/msg/"));
        let sep = format!("\n\n{}\nMSG: ", "=".repeat(80));
        assert_eq!(s.matches(&sep).count(), 9);
    }

    #[test]
    fn dependencies_come_depth_first_in_sorted_order() {
        // rosbag2's order for PoseStamped: Pose, its Point and Quaternion, then Header, Time.
        let s = POSE_STAMPED.schema_text();
        let names: Vec<&str> = s.lines().filter_map(|l| l.strip_prefix("MSG: ")).collect();
        assert_eq!(
            names,
            [
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "std_msgs/Header",
                "builtin_interfaces/Time"
            ]
        );
    }

    #[test]
    fn dds_names_follow_rmw() {
        assert_eq!(
            POSE_STAMPED.dds_name(),
            "geometry_msgs::msg::dds_::PoseStamped_"
        );
        assert_eq!(COMMAND.dds_name(), "quadsim_msgs::msg::dds_::Command_");
    }
}
