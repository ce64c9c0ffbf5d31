//! The live view's 3D scene (`foxglove.SceneUpdate`), made from the `markers` message alone, so
//! that a live node and a replayed recording draw the same: per vehicle, its arms from the
//! centre to each rotor, a disc over each rotor coloured as its thrust arrow, the arrows, all
//! frame-locked to the vehicle's body frame (they move with /tf at full rate), and its path as
//! a line in the world frame.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate, Timestamp, Vector3,
};

use crate::engine::markers::PER_VEHICLE;
use crate::ros::msgs::{ColorRgba, Marker, MarkerArray};
use crate::ros::urdf::{ROTOR_HEIGHT, ROTOR_RADIUS};

fn colour(c: &ColorRgba) -> Color {
    Color {
        r: c.r.into(),
        g: c.g.into(),
        b: c.b.into(),
        a: c.a.into(),
    }
}

fn pose(x: f64, y: f64, z: f64, q: Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(q),
    })
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// Rotates +x onto +z (arrows point along their pose's x axis).
const X_TO_Z: Quaternion = Quaternion {
    x: 0.0,
    y: -std::f64::consts::FRAC_1_SQRT_2,
    z: 0.0,
    w: std::f64::consts::FRAC_1_SQRT_2,
};

fn stamp(m: &Marker) -> Option<Timestamp> {
    Some(Timestamp::new(
        m.header.stamp.sec.max(0) as u32,
        m.header.stamp.nanosec,
    ))
}

/// One vehicle's entities from its five markers (four rotor arrows, the path).
fn vehicle(ms: &[Marker]) -> [SceneEntity; 2] {
    let (arrows, path) = ms.split_at(4);
    let (first, path) = (&arrows[0], &path[0]);
    let arm = arrows
        .iter()
        .map(|a| a.points[0].x.hypot(a.points[0].y))
        .fold(0.0, f64::max);
    let dark = Color {
        r: 0.2,
        g: 0.2,
        b: 0.22,
        a: 1.0,
    };
    let (w, h) = (0.06 * arm, 0.04 * arm);
    let body = SceneEntity {
        timestamp: stamp(first),
        frame_id: first.header.frame_id.clone(),
        id: format!("{}/body", first.ns),
        frame_locked: true,
        cubes: vec![
            CubePrimitive {
                pose: pose(0.0, 0.0, 0.0, IDENTITY),
                size: Some(Vector3 {
                    x: 2.0 * arm,
                    y: w,
                    z: h,
                }),
                color: Some(dark),
            },
            CubePrimitive {
                pose: pose(0.0, 0.0, 0.0, IDENTITY),
                size: Some(Vector3 {
                    x: w,
                    y: 2.0 * arm,
                    z: h,
                }),
                color: Some(dark),
            },
        ],
        cylinders: arrows
            .iter()
            .map(|a| CylinderPrimitive {
                pose: pose(a.points[0].x, a.points[0].y, ROTOR_HEIGHT * arm, IDENTITY),
                size: Some(Vector3 {
                    x: 2.0 * ROTOR_RADIUS * arm,
                    y: 2.0 * ROTOR_RADIUS * arm,
                    z: 0.02 * arm.max(0.5),
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(Color {
                    a: 0.85,
                    ..colour(&a.color)
                }),
            })
            .collect(),
        arrows: arrows
            .iter()
            .filter(|a| a.points[1].z > a.points[0].z)
            .map(|a| {
                let len = a.points[1].z - a.points[0].z;
                ArrowPrimitive {
                    pose: pose(a.points[0].x, a.points[0].y, ROTOR_HEIGHT * arm, X_TO_Z),
                    shaft_length: len * 0.8,
                    shaft_diameter: a.scale.x,
                    head_length: len * 0.2,
                    head_diameter: a.scale.y,
                    color: Some(colour(&a.color)),
                }
            })
            .collect(),
        ..SceneEntity::default()
    };
    let trail = SceneEntity {
        timestamp: stamp(path),
        frame_id: path.header.frame_id.clone(),
        id: format!("{}/path", path.ns),
        lines: vec![LinePrimitive {
            r#type: 0, // line strip
            pose: pose(0.0, 0.0, 0.0, IDENTITY),
            thickness: 3.0,
            scale_invariant: true,
            points: path
                .points
                .iter()
                .map(|p| Point3 {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                })
                .collect(),
            color: Some(colour(&path.color)),
            ..LinePrimitive::default()
        }],
        ..SceneEntity::default()
    };
    [body, trail]
}

/// The scene of `markers` (quadsim's own: five per vehicle slot); `None` if it is not laid out
/// so (another program's markers).
pub fn scene(markers: &MarkerArray) -> Option<SceneUpdate> {
    let ms = &markers.markers;
    if ms.is_empty() || !ms.len().is_multiple_of(PER_VEHICLE) {
        return None;
    }
    let mut update = SceneUpdate::default();
    for v in ms.chunks(PER_VEHICLE) {
        let ok = v[..4]
            .iter()
            .all(|a| a.r#type == Marker::ARROW && a.points.len() == 2)
            && v[4].r#type == Marker::LINE_STRIP;
        if !ok {
            return None;
        }
        if v.iter().any(|m| m.action == Marker::DELETE) {
            for kind in ["body", "path"] {
                update.deletions.push(SceneEntityDeletion {
                    timestamp: stamp(&v[0]),
                    r#type: 0, // matching id
                    id: format!("{}/{kind}", v[0].ns),
                });
            }
        } else {
            update.entities.extend(vehicle(v));
        }
    }
    Some(update)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::markers::{Markers, VehicleLook};
    use crate::ros::msgs::{Point, Time};

    #[test]
    fn a_vehicle_is_its_arms_rotors_arrows_and_path() {
        let mut m = Markers::new(10, 4.0);
        let look = VehicleLook {
            ns: "quad",
            world_frame: "world",
            body_frame: "base_link",
            arm_length: 0.5,
        };
        m.add(&look);
        m.add(&VehicleLook {
            ns: "quad1",
            ..look
        });
        for k in 0..3 {
            let p = Point {
                z: k as f64,
                ..Point::default()
            };
            m.update(0, Time::default(), p, [0.0, 2.0, 2.0, 4.0], 0.5, true);
            m.update(1, Time::default(), p, [1.0; 4], 0.5, k < 2);
        }
        let s = scene(&m.msg).expect("quadsim's markers");
        assert_eq!(s.entities.len(), 2);
        let body = &s.entities[0];
        assert_eq!(
            (body.id.as_str(), body.frame_id.as_str()),
            ("quad/body", "base_link")
        );
        assert!(body.frame_locked);
        assert_eq!(body.cubes[0].size.expect("size").x, 1.0);
        assert_eq!(body.cylinders.len(), 4);
        // The idle rotor has no arrow; the full one is red.
        assert_eq!(body.arrows.len(), 3);
        assert_eq!(body.cylinders[3].color.expect("colour").r, 1.0);
        let path = &s.entities[1];
        assert_eq!(path.frame_id, "world");
        assert_eq!(path.lines[0].points.len(), 10);
        // Vehicle 1 was deleted.
        let gone: Vec<&str> = s.deletions.iter().map(|d| d.id.as_str()).collect();
        assert_eq!(gone, ["quad1/body", "quad1/path"]);
    }

    #[test]
    fn other_markers_make_no_scene() {
        assert!(scene(&MarkerArray::default()).is_none());
        let one = MarkerArray {
            markers: vec![Marker::default(); 5],
        };
        assert!(scene(&one).is_none());
    }
}
