//! The placing actions: `place … on … [turned] [flipped about]`, `swap …
//! with …` and `add … on …`, each turning one binding of the rule's
//! variables into a configuration. The skipping ones are in `skips.rs`.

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

/// What `swap` made: the configuration and the site the step's part took.
pub struct Swapped {
    pub config: Configuration,
    pub site: MountAt,
}

/// `swap what with other`: `what` (not placed in `u`) goes on the mount the
/// placed `other` sits on, and `other` goes on `expected`, each through its
/// first mount whose kind fits.
pub fn swap(cx: &EdgeContext, what: &PartVal, other: &PartVal) -> Result<Swapped, String> {
    let (model, shapes, u) = (cx.model, cx.shapes, cx.u());
    let (p, q) = (single(what)?, single(other)?);
    if u.is_placed(p) {
        return Err(format!("{} is already placed", what.name));
    }
    let seat = cx
        .seat(q)
        .ok_or_else(|| format!("{} is not mounted on anything", other.name))?;
    let carries = (0..model.part_of(q).mounts.len())
        .map(|mount| MountAt { instance: q, mount })
        .any(|at| at != seat.moving && u.occupied.contains(&at));
    if carries {
        return Err(format!("{} carries other parts", other.name));
    }
    let first = &cx.step().matings[0];
    let expected = first.target;
    if expected.instance == q {
        return Err(format!(
            "{} is a mount of {} itself",
            model.mount_name(expected),
            other.name
        ));
    }
    let fits = |instance, site: MountAt| {
        cx.fitting_mount(instance, site).ok_or_else(|| {
            format!(
                "no mount of {} fits {}",
                model.instances[instance].name,
                model.mount_name(site)
            )
        })
    };
    let (p_own, q_own) = (fits(p, seat.target)?, fits(q, expected)?);
    // Both sites are on parts that stay: `other` carries nothing.
    let (Some(seat_parent), Some(expected_parent)) =
        (u.poses[seat.target.instance], u.poses[expected.instance])
    else {
        return Err("a site of the swap is not on a placed part".into());
    };
    let mut config = u.clone();
    // `other` leaves its seat and what it covered there (`occupies`).
    config.occupied.remove(&seat.moving);
    for at in &seat.occupies {
        config.occupied.remove(at);
    }
    config.poses.set(
        p,
        Some(mate(
            &seat_parent,
            shapes.frame(model, seat.target),
            shapes.frame(model, p_own),
            seat.turned,
        )),
    );
    config.poses.set(
        q,
        Some(mate(
            &expected_parent,
            shapes.frame(model, expected),
            shapes.frame(model, q_own),
            first.turned,
        )),
    );
    config.occupied.extend([p_own, q_own, expected]);
    Ok(Swapped {
        config,
        site: seat.target,
    })
}

/// `add what on site`: the step done as it should be (`v`), and `what`
/// mounted on `site` as well, through its first mount whose kind fits.
pub fn add(cx: &EdgeContext, what: &PartVal, site: MountAt) -> Result<Configuration, String> {
    let (model, shapes, v) = (cx.model, cx.shapes, cx.v());
    let q = single(what)?;
    if v.is_placed(q) {
        return Err(format!("{} is placed once the step is done", what.name));
    }
    let Some(parent) = v.poses[site.instance] else {
        return Err(format!(
            "{} is not on a placed part",
            model.mount_name(site)
        ));
    };
    if v.occupied.contains(&site) {
        return Err(format!(
            "{} is taken once the step is done",
            model.mount_name(site)
        ));
    }
    let own = cx
        .fitting_mount(q, site)
        .ok_or_else(|| format!("no mount of {} fits {}", what.name, model.mount_name(site)))?;
    let mut config = v.clone();
    config.poses.set(
        q,
        Some(mate(
            &parent,
            shapes.frame(model, site),
            shapes.frame(model, own),
            0.0,
        )),
    );
    config.occupied.extend([own, site]);
    Ok(config)
}

/// The one instance of a part value; groups are only placed whole.
fn single(part: &PartVal) -> Result<usize, String> {
    match part.instances.as_slice() {
        [one] => Ok(*one),
        _ => Err(format!(
            "{} is a group, and only single parts can be swapped or added",
            part.name
        )),
    }
}
