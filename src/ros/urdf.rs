//! `robot_description`: a URDF of the airframe(s), as RViz's RobotModel display and Foxglove's
//! URDF layer read it from the topic. One vehicle is one link named for its body frame
//! (`base_link`), with the "+" layout (docs/model.md) as visuals: a hub, two crossed arms of
//! `airframe.arm_length` and a rotor disc over each motor, and its mass and inertia. A named
//! fleet is one robot: a root link named for the world frame and each vehicle's link on a
//! floating joint, so that every link is placed by the vehicle's own /tf.

use std::fmt::Write as _;

use crate::dynamics::Airframe;
use crate::engine::markers::ROTORS;
use crate::engine::VehicleSpec;

/// The rotor disc radius per metre of arm.
pub const ROTOR_RADIUS: f64 = 0.3;
/// The rotor discs' height above the body origin per metre of arm.
pub const ROTOR_HEIGHT: f64 = 0.06;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn link(out: &mut String, name: &str, a: &Airframe) {
    let l = a.arm_length;
    let [ixx, iyy, izz] = a.inertia;
    let visual = |out: &mut String, name: &str, xyz: [f64; 3], geometry: String, material: &str| {
        let [x, y, z] = xyz;
        let _ = write!(
            out,
            "    <visual name=\"{name}\">\n      <origin xyz=\"{x} {y} {z}\" rpy=\"0 0 0\"/>\n      \
             <geometry>{geometry}</geometry>\n      <material name=\"{material}\"/>\n    </visual>\n"
        );
    };
    let _ = writeln!(out, "  <link name=\"{}\">", esc(name));
    let _ = write!(
        out,
        "    <inertial>\n      <mass value=\"{}\"/>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n      \
         <inertia ixx=\"{ixx}\" ixy=\"0\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/>\n    </inertial>\n",
        a.mass
    );
    let (w, h) = (0.06 * l, 0.04 * l);
    visual(
        out,
        "hub",
        [0.0, 0.0, 0.0],
        format!(
            "<cylinder radius=\"{}\" length=\"{}\"/>",
            0.15 * l,
            0.08 * l
        ),
        "body",
    );
    visual(
        out,
        "arm_x",
        [0.0, 0.0, 0.0],
        format!("<box size=\"{} {w} {h}\"/>", 2.0 * l),
        "body",
    );
    visual(
        out,
        "arm_y",
        [0.0, 0.0, 0.0],
        format!("<box size=\"{w} {} {h}\"/>", 2.0 * l),
        "body",
    );
    for (i, [x, y]) in ROTORS.into_iter().enumerate() {
        visual(
            out,
            &format!("rotor_{}", i + 1),
            [x * l, y * l, ROTOR_HEIGHT * l],
            format!(
                "<cylinder radius=\"{}\" length=\"{}\"/>",
                ROTOR_RADIUS * l,
                0.02 * l
            ),
            // Motor 1 (front) marks the heading.
            if i == 0 { "front_rotor" } else { "rotor" },
        );
    }
    out.push_str("  </link>\n");
}

/// The URDF of `vehicles` (one: a single-link robot; more, or `fleet`: one robot of all of
/// them on floating joints under the world frame).
pub fn urdf(robot: &str, vehicles: &[VehicleSpec], fleet: bool) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<?xml version=\"1.0\"?>\n<robot name=\"{}\">\n  \
         <material name=\"body\"><color rgba=\"0.2 0.2 0.22 1\"/></material>\n  \
         <material name=\"rotor\"><color rgba=\"0.3 0.6 0.9 0.8\"/></material>\n  \
         <material name=\"front_rotor\"><color rgba=\"0.95 0.45 0.1 0.8\"/></material>\n",
        esc(robot)
    );
    match vehicles {
        [one] if !fleet => link(&mut out, &one.body_frame, &one.airframe),
        _ => {
            let world = vehicles.first().map_or("world", |v| &v.world_frame);
            let _ = writeln!(out, "  <link name=\"{}\"/>", esc(world));
            for v in vehicles {
                link(&mut out, &v.body_frame, &v.airframe);
                let _ = write!(
                    out,
                    "  <joint name=\"{}_joint\" type=\"floating\">\n    <parent link=\"{}\"/>\n    \
                     <child link=\"{}\"/>\n  </joint>\n",
                    esc(&v.name),
                    esc(world),
                    esc(&v.body_frame)
                );
            }
        }
    }
    out.push_str("</robot>\n");
    out
}

/// The `robot_description` of `config`'s vehicles as published and recorded: the CDR of a
/// `std_msgs/String`.
pub fn description_cdr(config: &crate::config::Config) -> Vec<u8> {
    let text = urdf("quadsim", &VehicleSpec::fleet(config), config.fleet.named());
    let mut cdr = Vec::new();
    crate::ros::msgs::to_cdr(&crate::ros::msgs::RosString { data: text }, &mut cdr);
    cdr
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn one_vehicle_is_one_link_with_the_airframe_geometry() {
        let mut c = Config::default();
        c.airframe.arm_length = 0.25;
        let u = urdf("quad", &[VehicleSpec::single(&c)], false);
        assert!(u.contains("<link name=\"base_link\">"));
        assert_eq!(u.matches("<link ").count(), 1);
        assert!(u.contains("<box size=\"0.5 "));
        assert!(u.contains("<origin xyz=\"0 0.25 0.015\""), "{u}");
        assert!(u.contains("<mass value=\"0.8\"/>"));
        assert!(!u.contains("<joint"));
    }

    #[test]
    fn a_fleet_is_one_robot_on_floating_joints() {
        let mut c = Config::default();
        c.fleet.count = Some(3);
        let u = urdf("quadsim", &VehicleSpec::fleet(&c), true);
        assert_eq!(u.matches("type=\"floating\"").count(), 3);
        assert!(u.contains("<child link=\"quad2/base_link\"/>"));
        assert!(u.contains("<link name=\"world\"/>"));
    }
}
