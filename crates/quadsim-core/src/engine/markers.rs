//! `markers` (`visualization_msgs/MarkerArray`), what RViz and Foxglove draw of each vehicle
//! besides its model: an arrow per rotor along its thrust (length and colour by thrust, in the
//! body frame, frame-locked) and the path of the last `publish.markers_trail` seconds (in the
//! world frame). Updated in place at `publish.markers_rate_hz`: no allocation after the first.

use crate::msg::{ColorRgba, Header, Marker, MarkerArray, Point, Time};

/// Markers per vehicle: four rotor arrows, then the path.
pub const PER_VEHICLE: usize = 5;

/// The rotor positions of the "+" layout in the body frame (FLU), motors 1–4 (docs/model.md), per
/// metre of arm.
pub const ROTORS: [[f64; 2]; 4] = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];

/// What the markers of one vehicle are drawn from.
#[derive(Clone, Debug)]
pub struct VehicleLook<'a> {
    /// The markers' namespace (the vehicle's name).
    pub ns: &'a str,
    pub world_frame: &'a str,
    pub body_frame: &'a str,
    pub arm_length: f64,
}

/// The colour of a rotor at `fraction` of full thrust: blue (idle) through green to red (full).
pub fn thrust_colour(fraction: f64) -> ColorRgba {
    let f = fraction.clamp(0.0, 1.0) as f32;
    let (r, g, b) = if f < 0.5 {
        (0.0, 2.0 * f, 1.0 - 2.0 * f)
    } else {
        (2.0 * f - 1.0, 2.0 - 2.0 * f, 0.0)
    };
    ColorRgba { r, g, b, a: 1.0 }
}

/// The markers of every vehicle slot, and each one's path so far.
#[derive(Clone, Debug, Default)]
pub struct Markers {
    pub msg: MarkerArray,
    /// Path points kept per vehicle.
    trail_len: usize,
    thrust_max: f64,
}

impl Markers {
    /// Markers for `trail_len` path points, arrows scaled to `thrust_max` [N].
    pub fn new(trail_len: usize, thrust_max: f64) -> Self {
        Markers {
            msg: MarkerArray::default(),
            trail_len: trail_len.max(1),
            thrust_max,
        }
    }

    /// Adds a vehicle slot's markers (allocates: start-up and spawns only).
    pub fn add(&mut self, look: &VehicleLook<'_>) {
        let arrow = |id: i32| Marker {
            header: Header {
                stamp: Time::default(),
                frame_id: look.body_frame.into(),
            },
            ns: look.ns.into(),
            id,
            r#type: Marker::ARROW,
            frame_locked: true,
            // Shaft diameter, head diameter, head length [m].
            scale: crate::msg::Vector3 {
                x: 0.04 * look.arm_length,
                y: 0.08 * look.arm_length,
                z: 0.1 * look.arm_length,
            },
            points: vec![Point::default(); 2],
            ..Marker::default()
        };
        for id in 0..4 {
            self.msg.markers.push(arrow(id));
        }
        self.msg.markers.push(Marker {
            header: Header {
                stamp: Time::default(),
                frame_id: look.world_frame.into(),
            },
            ns: look.ns.into(),
            id: 4,
            r#type: Marker::LINE_STRIP,
            // Line width [m].
            scale: crate::msg::Vector3 {
                x: 0.02 * look.arm_length.max(0.25),
                ..Default::default()
            },
            color: ColorRgba {
                r: 1.0,
                g: 0.6,
                b: 0.1,
                a: 0.9,
            },
            points: Vec::with_capacity(self.trail_len),
            ..Marker::default()
        });
    }

    /// Vehicle `v` at `stamp`: at `p` (world), its motors at `motors` [N], rotors
    /// `arm_length` from the centre; `active: false` deletes its markers.
    pub fn update(
        &mut self,
        v: usize,
        stamp: Time,
        p: Point,
        motors: [f64; 4],
        arm_length: f64,
        active: bool,
    ) {
        let Some(ms) = self
            .msg
            .markers
            .get_mut(v * PER_VEHICLE..(v + 1) * PER_VEHICLE)
        else {
            return;
        };
        let (arrows, path) = ms.split_at_mut(4);
        for ((m, f), [x, y]) in arrows.iter_mut().zip(motors).zip(ROTORS) {
            let fraction = if self.thrust_max > 0.0 {
                f / self.thrust_max
            } else {
                0.0
            };
            m.header.stamp = stamp;
            m.action = if active { Marker::ADD } else { Marker::DELETE };
            let base = Point {
                x: x * arm_length,
                y: y * arm_length,
                z: 0.0,
            };
            m.points[0] = base;
            m.points[1] = Point {
                z: fraction.clamp(0.0, 1.0) * arm_length,
                ..base
            };
            m.color = thrust_colour(fraction);
        }
        let path = &mut path[0];
        path.header.stamp = stamp;
        path.action = if active { Marker::ADD } else { Marker::DELETE };
        if active {
            // The path starts as all its points at the first position, so that the message
            // has its full size (and its buffers theirs) from the first update on.
            if path.points.is_empty() {
                path.points.resize(self.trail_len, p);
            } else {
                path.points.remove(0);
                path.points.push(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn look() -> VehicleLook<'static> {
        VehicleLook {
            ns: "quad",
            world_frame: "world",
            body_frame: "base_link",
            arm_length: 0.5,
        }
    }

    #[test]
    fn arrows_stand_on_the_rotors_and_grow_with_thrust() {
        let mut m = Markers::new(3, 4.0);
        m.add(&look());
        let p = Point {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        };
        m.update(0, Time::default(), p, [0.0, 1.0, 2.0, 4.0], 0.5, true);
        let a = &m.msg.markers;
        assert_eq!(a.len(), PER_VEHICLE);
        // Motor 2 is on the left (+y), motor 4 on the right (−y) (docs/model.md).
        assert_eq!((a[1].points[0].x, a[1].points[0].y), (0.0, 0.5));
        assert_eq!((a[3].points[0].x, a[3].points[0].y), (0.0, -0.5));
        assert_eq!(a[0].points[1].z, 0.0);
        assert_eq!(a[2].points[1].z, 0.25);
        assert_eq!(a[3].points[1].z, 0.5);
        // Idle is blue, full thrust red.
        assert_eq!((a[0].color.b, a[0].color.r), (1.0, 0.0));
        assert_eq!((a[3].color.b, a[3].color.r), (0.0, 1.0));
        assert!(a.iter().all(|m| m.ns == "quad"));
        assert_eq!(a[0].header.frame_id, "base_link");
        assert_eq!(a[4].header.frame_id, "world");
    }

    #[test]
    fn the_path_keeps_its_last_points_and_a_deleted_vehicle_is_deleted() {
        let mut m = Markers::new(3, 4.0);
        m.add(&look());
        for k in 0..5 {
            let p = Point {
                x: k as f64,
                ..Point::default()
            };
            m.update(0, Time::default(), p, [1.0; 4], 0.5, true);
        }
        let xs: Vec<f64> = m.msg.markers[4].points.iter().map(|p| p.x).collect();
        assert_eq!(xs, [2.0, 3.0, 4.0]);
        let mut fresh = Markers::new(3, 4.0);
        fresh.add(&look());
        fresh.update(
            0,
            Time::default(),
            Point {
                x: 7.0,
                ..Point::default()
            },
            [1.0; 4],
            0.5,
            true,
        );
        assert!(fresh.msg.markers[4].points.iter().all(|p| p.x == 7.0));
        assert_eq!(fresh.msg.markers[4].points.len(), 3);
        m.update(0, Time::default(), Point::default(), [1.0; 4], 0.5, false);
        assert!(m.msg.markers.iter().all(|m| m.action == Marker::DELETE));
    }
}
