//! The true plant of a configuration as a MuJoCo model (MJCF): the arm of
//! eq. (52) as two hinges on one axis, for the MuJoCo plant peer
//! (`examples/mujoco/`, docs/mujoco.md).
//!
//! - the link: a hinge `link` with damping Fa, a body whose mass m at a
//!   distance d below the axis gives the gravity torque M g l sin q1
//!   (m d = M l) and whose inertia about the axis is Ja. A point mass M at
//!   l would give M l² (1.25 with the paper's values) > Ja (1): so half of
//!   Ja comes from the mass (m d² = Ja / 2, hence d = Ja / (2 M l) and
//!   m = M l / d) and half from the body's own inertia;
//! - the rotor: a hinge `motor` on the same axis with damping Fm (viscous
//!   friction, MJCF `damping`; `frictionloss` would be Coulomb friction),
//!   a body of inertia Jm centred on the axis (no gravity torque);
//! - the joint's spring: a fixed tendon `spring` of length q1 − q2,
//!   stiffness k and rest length 0, so the link feels −k (q1 − q2) and the
//!   rotor +k (q1 − q2);
//! - an actuator `motor` on the rotor's hinge, gear 1: its control is the
//!   torque u in N·m, unlimited (the plant limits it to ±u_max, and says
//!   so in plant-state, as every plant of the wire contract does);
//! - MuJoCo's RK4 at the configured period over `plant.substeps`, contacts
//!   off (nothing touches), and the initial state in a keyframe `x0`.
//!
//! What MJCF cannot express is refused by name ([`MjcfError`]), never
//! dropped: a Km that is not k / Jm (the `printed` preset, `plant.km`),
//! the parameter term π, and the faults of `[[faults]]`.
//!
//! ```
//! use flexjoint_control::config::Config;
//!
//! let xml = flexjoint_control::mjcf::arm(&Config::default())?;
//! assert!(xml.contains(r#"<fixed name="spring" stiffness="200""#));
//! # Ok::<(), flexjoint_control::mjcf::MjcfError>(())
//! ```

use std::fmt::Write;

use crate::config::Config;

/// Why a configuration has no MJCF.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MjcfError {
    /// MuJoCo's rotor feels k (q1 − q2) / Jm: Km is k / Jm by construction.
    #[error(
        "plant Km = {km} is not k/Jm = {k_over_jm}: a MuJoCo arm's spring acts on both hinges, so its Km is k/Jm (the `printed` preset and `plant.km` have no MJCF)"
    )]
    KmNotKOverJm { km: f64, k_over_jm: f64 },
    /// The term b βᵀ(y, u) π is no physics a body or joint has.
    #[error("plant.pi = {pi:?}: the parameter term b·βᵀ(y,u)·π has no MJCF (set it to [0, 0])")]
    ParameterTerm { pi: [f64; 2] },
    /// Faults are events in time; a model is a body.
    #[error(
        "[[faults]] ({kinds}): a fault changes the plant during the run, which an MJCF model cannot say (write the changed model instead, e.g. another stiffness)"
    )]
    Faults { kinds: String },
}

/// Whether MJCF can say everything the configuration's plant is.
fn expressible(cfg: &Config) -> Result<(), MjcfError> {
    let p = &cfg.plant;
    let c = p.coeffs();
    let k_over_jm = p.stiffness / p.motor_inertia;
    if (c.km - k_over_jm).abs() > 1e-12 * k_over_jm {
        return Err(MjcfError::KmNotKOverJm {
            km: c.km,
            k_over_jm,
        });
    }
    if p.pi != [0.0, 0.0] {
        return Err(MjcfError::ParameterTerm { pi: p.pi });
    }
    if !cfg.faults.is_empty() {
        let kinds: Vec<String> = cfg.faults.iter().map(ToString::to_string).collect();
        return Err(MjcfError::Faults {
            kinds: kinds.join(", "),
        });
    }
    Ok(())
}

/// The configuration's true plant as an MJCF document.
pub fn arm(cfg: &Config) -> Result<String, MjcfError> {
    expressible(cfg)?;
    let p = &cfg.plant;
    let ml = p.mass * p.com_length;
    let d = p.link_inertia / (2.0 * ml);
    let m = ml / d;
    let body_inertia = p.link_inertia / 2.0;
    let jm = p.motor_inertia;
    let timestep = 1.0 / (cfg.sim.rate * f64::from(p.substeps));
    let [q1, q1_dot, q2, q2_dot] = p.x0;
    let mut x = String::new();
    let w = &mut x;
    // Writing to a String cannot fail.
    let _ = writeln!(
        w,
        r#"<!-- The flexible-joint arm of eq. (52), written by `bench config --mjcf`
     from its scenario (`bench config` with the same flags prints it;
     common/control/src/mjcf.rs says how each
     setting maps). Link: m d = M l = {ml} and m d^2 + I = Ja = {ja}, with
     m d^2 = Ja/2 (a point mass M at l would give M l^2 = {mll} alone).
     Rotor: inertia Jm = {jm}, damping Fm = {fm}. Spring: a fixed tendon
     of length q1 - q2, stiffness k = {k}, rest length 0. -->"#,
        ml = ml,
        ja = p.link_inertia,
        mll = p.mass * p.com_length * p.com_length,
        jm = jm,
        fm = p.motor_friction,
        k = p.stiffness,
    );
    let _ = writeln!(w, r#"<mujoco model="flexjoint-arm">"#);
    let _ = writeln!(
        w,
        r#"  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{timestep}" integrator="RK4" gravity="0 0 -{g}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link">
      <joint name="link" type="hinge" axis="0 1 0" damping="{fa}"/>
      <inertial pos="0 0 -{d}" mass="{m}" diaginertia="{bi} {bi} {bi}"/>
      <geom type="capsule" fromto="0 0 0 0 0 -{len}" size="0.03" rgba="0.2 0.5 0.8 1"/>
    </body>
    <body name="rotor">
      <joint name="motor" type="hinge" axis="0 1 0" damping="{fm}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="{jm} {jm} {jm}"/>
      <geom type="cylinder" fromto="0 -0.06 0 0 -0.1 0" size="0.08" rgba="0.8 0.4 0.1 1"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring" stiffness="{k}" springlength="0">
      <joint joint="link" coef="1"/>
      <joint joint="motor" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="motor" joint="motor" gear="1"/>
  </actuator>
  <keyframe>
    <key name="x0" qpos="{q1} {q2}" qvel="{q1_dot} {q2_dot}"/>
  </keyframe>
</mujoco>"#,
        g = p.gravity,
        fa = p.link_friction,
        len = 2.0 * d,
        bi = body_inertia,
        fm = p.motor_friction,
        k = p.stiffness,
    );
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Preset;

    /// The numbers of attribute `name` of the first element that starts
    /// with `tag`.
    fn attr(xml: &str, tag: &str, name: &str) -> Vec<f64> {
        let rest = &xml[xml.find(tag).unwrap_or_else(|| panic!("no {tag}"))..];
        let rest = &rest[..rest.find('>').unwrap()];
        let key = format!(" {name}=\"");
        let start = rest
            .find(&key)
            .unwrap_or_else(|| panic!("no {name} in {rest}"))
            + key.len();
        let end = start + rest[start..].find('"').unwrap();
        rest[start..end]
            .split(' ')
            .map(|v| v.parse().unwrap())
            .collect()
    }

    #[test]
    fn the_link_has_the_papers_gravity_torque_and_inertia() {
        let cfg = Config::default();
        let xml = arm(&cfg).unwrap();
        let link = "<inertial pos=\"0 0 -";
        let m = attr(&xml, link, "mass")[0];
        let d = -attr(&xml, link, "pos")[2];
        let i = attr(&xml, link, "diaginertia")[1];
        let p = &cfg.plant;
        assert!(
            (m * d - p.mass * p.com_length).abs() < 1e-12,
            "m d = {}",
            m * d
        );
        assert!((m * d * d + i - p.link_inertia).abs() < 1e-12);
        assert_eq!(attr(&xml, "<fixed", "stiffness"), [p.stiffness]);
        assert_eq!(
            attr(&xml, "<joint name=\"motor\"", "damping"),
            [p.motor_friction]
        );
        assert_eq!(
            attr(&xml, "<inertial pos=\"0 0 0\"", "diaginertia"),
            [p.motor_inertia; 3]
        );
        assert_eq!(
            attr(&xml, "<option", "timestep"),
            [1.0 / (cfg.sim.rate * 4.0)]
        );
        assert_eq!(attr(&xml, "<option", "gravity"), [0.0, 0.0, -p.gravity]);
    }

    #[test]
    fn what_mjcf_cannot_say_is_refused_by_name() {
        let mut printed = Config::default();
        printed.plant.preset = Preset::Printed;
        let e = arm(&printed).unwrap_err().to_string();
        assert!(e.contains("Km = 4500") && e.contains("printed"), "{e}");
        let mut pi = Config::default();
        pi.plant.pi = [0.0, 0.5];
        assert!(arm(&pi).unwrap_err().to_string().contains("plant.pi"));
        let faults = Config {
            faults: vec!["stiffness=0.5@2".parse().unwrap()],
            ..Config::default()
        };
        let e = arm(&faults).unwrap_err().to_string();
        assert!(e.contains("[[faults]] (stiffness=0.5@2)"), "{e}");
    }
}
