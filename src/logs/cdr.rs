//! ROS 2 messages in CDR (little-endian, XCDR1 plain encapsulation) and their `ros2msg`
//! schema texts, each with every dependent type.

/// A CDR buffer: the 4-byte encapsulation header, then fields aligned to their size
/// relative to the end of the header.
pub struct Cdr {
    buf: Vec<u8>,
}

impl Cdr {
    /// An empty little-endian message.
    pub fn new() -> Self {
        Cdr {
            buf: vec![0, 1, 0, 0],
        }
    }
    fn align(&mut self, n: usize) {
        while (self.buf.len() - 4) % n != 0 {
            self.buf.push(0);
        }
    }
    /// uint32.
    pub fn u32(&mut self, x: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }
    /// int32.
    pub fn i32(&mut self, x: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }
    /// float64.
    pub fn f64(&mut self, x: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&x.to_le_bytes());
        self
    }
    /// string: length with the terminating NUL, bytes, NUL.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }
    /// string[].
    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) -> &mut Self {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
        self
    }
    /// float64[].
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
        self
    }
    /// std_msgs/Float64MultiArray: one dimension labelled `label` (what the entries are,
    /// with the unit), no offset, the data.
    pub fn multi_array(&mut self, label: &str, data: &[f64]) -> &mut Self {
        self.u32(1)
            .string(label)
            .u32(data.len() as u32)
            .u32(data.len() as u32)
            .u32(0)
            .f64s(data)
    }

    /// std_msgs/Header with a stamp of `t` seconds (simulation time from 0).
    pub fn header(&mut self, t: f64, frame_id: &str) -> &mut Self {
        let ns = (t * 1e9).round() as i64;
        self.i32((ns / 1_000_000_000) as i32)
            .u32((ns % 1_000_000_000) as u32)
            .string(frame_id)
    }
    /// The encoded bytes.
    pub fn finish(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }
}

impl Default for Cdr {
    fn default() -> Self {
        Cdr::new()
    }
}

const SEPARATOR: &str =
    "================================================================================";

/// A schema text: the type's own definition, then each dependency after the separator.
fn schema(own: &str, deps: &[(&str, &str)]) -> String {
    let mut s = own.to_string();
    for (name, text) in deps {
        s += &format!("{SEPARATOR}\nMSG: {name}\n{text}");
    }
    s
}

const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
);
const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n");

/// `std_msgs/msg/String`.
pub fn string_schema() -> String {
    schema("string data\n", &[])
}

/// `std_msgs/msg/Float64MultiArray`.
pub fn float64_multi_array_schema() -> String {
    schema(
        "std_msgs/MultiArrayLayout layout\nfloat64[] data\n",
        &[
            (
                "std_msgs/MultiArrayLayout",
                "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n",
            ),
            (
                "std_msgs/MultiArrayDimension",
                "string label\nuint32 size\nuint32 stride\n",
            ),
        ],
    )
}

/// `sensor_msgs/msg/JointState`.
pub fn joint_state_schema() -> String {
    schema(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
        &[HEADER, TIME],
    )
}

/// `tf2_msgs/msg/TFMessage`.
pub fn tf_message_schema() -> String {
    schema(
        "geometry_msgs/TransformStamped[] transforms\n",
        &[
            (
                "geometry_msgs/TransformStamped",
                "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
            ),
            HEADER,
            TIME,
            (
                "geometry_msgs/Transform",
                "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
            ),
            ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
            (
                "geometry_msgs/Quaternion",
                "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
            ),
        ],
    )
}
