//! Simulator outputs → the state messages of the topic tables of docs/node.md and
//! docs/recordings.md: REP-103 frames, REP-145 IMU.
//!
//! The messages live in one [`StateMessages`] that is updated in place every tick, so a tick
//! allocates nothing.

use crate::dynamics::{rotate, rotate_inverse, RigidBody};
use crate::msg::{
    Header, Imu, Odometry, Pose, PoseStamped, Quaternion, Time, Twist, TwistStamped, Vector3,
};
use crate::sim::Outputs;
use crate::time::Stamp;

/// The fixed world frame (ENU, z up).
pub const WORLD_FRAME: &str = "world";
/// The body frame (FLU).
pub const BODY_FRAME: &str = "base_link";

/// A body state as a `geometry_msgs/Pose`.
pub fn pose_of(b: &RigidBody) -> Pose {
    Pose {
        position: Vector3::from(&b.p),
        orientation: Quaternion {
            x: b.q.i,
            y: b.q.j,
            z: b.q.k,
            w: b.q.w,
        },
    }
}

/// The four state topics' messages.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMessages {
    pub pose: PoseStamped,
    pub twist: TwistStamped,
    pub odom: Odometry,
    pub imu: Imu,
}

fn header(frame: &str) -> Header {
    Header {
        stamp: Time::default(),
        frame_id: frame.to_string(),
    }
}

impl StateMessages {
    /// `gyro_var`/`accel_var` fill the IMU covariance diagonals [(rad/s)², (m/s²)²]; frames
    /// [`WORLD_FRAME`] and [`BODY_FRAME`].
    pub fn new(gyro_var: f64, accel_var: f64) -> Self {
        Self::framed(gyro_var, accel_var, WORLD_FRAME, BODY_FRAME)
    }

    /// [`StateMessages::new`] for a vehicle whose frames are `world` and `body`.
    pub fn framed(gyro_var: f64, accel_var: f64, world: &str, body: &str) -> Self {
        let diag = |v: f64| [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v];
        let odom = Odometry {
            header: header(world),
            child_frame_id: body.to_string(),
            ..Odometry::default()
        };
        StateMessages {
            pose: PoseStamped {
                header: header(world),
                pose: Pose::default(),
            },
            twist: TwistStamped {
                header: header(world),
                twist: Twist::default(),
            },
            odom,
            imu: Imu {
                header: header(body),
                angular_velocity_covariance: diag(gyro_var),
                linear_acceleration_covariance: diag(accel_var),
                ..Imu::default()
            },
        }
    }

    /// The IMU message's gyro and accelerometer covariance diagonals (a parameter change).
    pub fn set_imu_variances(&mut self, gyro_var: f64, accel_var: f64) {
        let diag = |v: f64| [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v];
        self.imu.angular_velocity_covariance = diag(gyro_var);
        self.imu.linear_acceleration_covariance = diag(accel_var);
    }

    /// Fills every message from the outputs of the tick at `t`.
    pub fn update(&mut self, t: Stamp, out: &Outputs) {
        let stamp = Time::from(t);
        let b = &out.body;
        let pose = pose_of(b);
        self.pose.header.stamp = stamp;
        self.pose.pose = pose;

        self.twist.header.stamp = stamp;
        self.twist.twist = Twist {
            linear: Vector3::from(&b.v),
            angular: Vector3::from(&rotate(&b.q, &b.w)),
        };

        self.odom.header.stamp = stamp;
        self.odom.pose.pose = pose;
        self.odom.twist.twist = Twist {
            linear: Vector3::from(&rotate_inverse(&b.q, &b.v)),
            angular: Vector3::from(&b.w),
        };

        self.imu.header.stamp = stamp;
        self.imu.orientation = pose.orientation;
        self.imu.angular_velocity = Vector3::from(&out.imu.gyro);
        self.imu.linear_acceleration = Vector3::from(&out.imu.accel);
    }
}
