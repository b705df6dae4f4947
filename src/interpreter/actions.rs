//! The actions: `place … on … [turned] [flipped about]` and `omit`, each
//! turning one binding of the rule's variables into a configuration.

use super::context::EdgeContext;
use super::value::PartVal;
use crate::geometry::mate;
use crate::graph::config::Configuration;
use crate::model::MountAt;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// `turned ANGLE about AXIS`: the angle and the signed axis of the mating
/// mount's frame it turns about.
#[derive(Debug, Clone, Copy)]
pub struct Turn {
    pub angle: f64,
    pub about: (i8, usize),
}

/// `place what on site`. `Err` says why the placement does not apply.
pub fn place(
    cx: &EdgeContext,
    what: &PartVal,
    site: MountAt,
    turn: Turn,
    flipped: Option<(i8, usize)>,
) -> Result<Configuration, String> {
    let (model, shapes, u) = (cx.model, cx.shapes, cx.u());
    let Some(site_parent) = u.poses[site.instance] else {
        return Err(format!(
            "{} is not on a placed part",
            model.mount_name(site)
        ));
    };
    if let Some(&i) = what.instances.iter().find(|&&i| u.is_placed(i)) {
        return Err(format!("{} is already placed", model.instances[i].name));
    }
    if what.instances.contains(&site.instance) {
        return Err(format!("{} cannot be mounted on itself", what.name));
    }
    let first = &cx.step().matings[0];
    // About the facing axis a turn adds to the step's own, as `mate` turns;
    // about another axis it turns the mating mount's frame (`tilted`).
    let (sign, axis) = turn.about;
    let facing = axis == 2;
    let turned = first.turned
        + if facing {
            f64::from(sign) * turn.angle
        } else {
            0.0
        };
    let tilt = (!facing).then(|| tilt(axis, f64::from(sign) * turn.angle));
    let mating_frame = |at: MountAt| {
        let frame = turned_over(cx, at, flipped);
        match tilt {
            Some(t) => frame * t.inverse(),
            None => frame,
        }
    };
    let site_frame = shapes.frame(model, site);
    // The pose the step's own part would take on the site.
    let own_frame = mating_frame(first.moving);
    let own_pose = mate(&site_parent, site_frame, &own_frame, turned);
    let mut config = u.clone();
    config.occupied.insert(site);
    let group = cx.step().added();
    if what.instances == group {
        let anchor = cx.v().poses[first.moving.instance]
            .ok_or("the step's part is not placed by the step")?;
        for &i in &group {
            let in_v = cx.v().poses[i].ok_or("a member of the group is not placed by the step")?;
            config
                .poses
                .set(i, Some(own_pose * anchor.inverse() * in_v));
        }
        config.occupied.insert(first.moving);
        for m in &cx.step().matings[1..] {
            config.occupied.extend(
                [m.moving, m.target]
                    .into_iter()
                    .chain(m.occupies.iter().copied()),
            );
        }
        return Ok(config);
    }
    let [other] = what.instances.as_slice() else {
        return Err(format!(
            "{} is a group, and only the step's own group can be placed",
            what.name
        ));
    };
    let site_kind = &model.mount(site).kind;
    let fitting = model
        .part_of(*other)
        .mounts
        .iter()
        .position(|m| model.fits(&m.kind, site_kind));
    let pose = match fitting {
        Some(mount) => {
            let own = MountAt {
                instance: *other,
                mount,
            };
            config.occupied.insert(own);
            mate(&site_parent, site_frame, &mating_frame(own), turned)
        }
        None => own_pose,
    };
    config.poses.set(*other, Some(pose));
    Ok(config)
}

/// A rotation by `angle` about axis `axis` (0 or 1) of a mount frame.
/// Mating through `frame * tilt.inverse()` turns the part about that axis
/// of its mating mount as `mate` leaves it (after the step's own turn),
/// through the mount's origin.
fn tilt(axis: usize, angle: f64) -> Isometry3<f64> {
    let mut v = Vector3::zeros();
    v[axis] = 1.0;
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(v), angle),
    )
}

/// The frame of mount `at` on its part turned over: a half turn about one
/// of the part's own axes through the centre of its bounding box. Mating
/// through this frame puts the part upside down with the point where its
/// mount ended up on the site (a pin inserted head first, a board face
/// down).
fn turned_over(cx: &EdgeContext, at: MountAt, flipped: Option<(i8, usize)>) -> Isometry3<f64> {
    let frame = *cx.shapes.frame(cx.model, at);
    let Some((_, axis)) = flipped else {
        return frame;
    };
    let mut v = Vector3::zeros();
    v[axis] = 1.0;
    let centre = cx
        .shapes
        .of(cx.model, at.instance)
        .mesh
        .bounds()
        .centre()
        .coords;
    let half_turn = UnitQuaternion::from_axis_angle(&Unit::new_normalize(v), std::f64::consts::PI);
    Translation3::from(centre)
        * Isometry3::from_parts(Translation3::identity(), half_turn)
        * Translation3::from(-centre)
        * frame
}

/// `omit`: for each step leaving `v` whose part is not placed in `u` and
/// whose target mount is on a part placed in `u` and free there, that step
/// applied to `u`. Returns the skipped-to step with its configuration.
pub fn omit(cx: &EdgeContext) -> Vec<(usize, Configuration)> {
    let u = cx.u();
    let mut out = Vec::new();
    for step in cx.next_steps() {
        let t = &cx.model.steps[step];
        let target = t.matings[0].target;
        let applies = t.added().iter().all(|&i| !u.is_placed(i))
            && u.is_placed(target.instance)
            && !u.occupied.contains(&target);
        if !applies {
            continue;
        }
        if let Some(config) = u.apply(cx.model, cx.shapes, t) {
            out.push((step, config));
        }
    }
    out
}
