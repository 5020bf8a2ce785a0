//! The catalogue of 50 classes, built from procedural body-plan families.
//!
//! SHREC'15 has 50 classes, several sharing a body plan (dog1/dog2, bird1/bird2, several
//! humanoids; Lian et al. 2015, section 2 and figure 2). Here each family is one builder function
//! whose parameters (proportions, part counts) give several classes, so classes of one family
//! are close but distinct. Models are about 2 units across, z up. Class order puts ten robust,
//! chunky classes first: they make the small default benchmark.

use crate::geom::{add, normalize, scale, V3};
use crate::plan::{hinge, sym, BodyPlan, Limits, FIXED};

/// Number of classes in the catalogue.
pub const NUM_CLASSES: usize = 50;

/// The names of all classes, in catalogue order.
pub fn class_names() -> Vec<String> {
    (0..NUM_CLASSES).map(|i| class(i).name).collect()
}

/// Class `i` (taken modulo [`NUM_CLASSES`]).
pub fn class(i: usize) -> BodyPlan {
    let h = Human::default();
    let q = Quad::default();
    match i % NUM_CLASSES {
        0 => humanoid("human", &h),
        1 => quadruped("dog1", &q),
        2 => tentacled("octopus", 8, 4, 0.36, 0.11, 0.42, false),
        3 => hand("hand", 5, 0.115, 1.0),
        4 => snake("snake", 12, 0.13, 0.32),
        5 => pliers("pliers", 0.09, 1.0),
        6 => bird("bird1", 0.35, 0.45, 0.09),
        7 => quadruped(
            "dog2",
            &Quad {
                body_len: 1.05,
                leg_len: 0.62,
                neck_len: 0.3,
                snout: 0.32,
                tail_len: 0.45,
                ..q
            },
        ),
        8 => humanoid(
            "child",
            &Human {
                head: 0.22,
                arm_len: 0.6,
                leg_len: 0.62,
                torso_len: 0.42,
                ..h
            },
        ),
        9 => starfish("starfish", 5, 0.55, 0.13, 3),
        10 => glasses("glasses", 0.3, 1.0),
        11 => humanoid(
            "ape",
            &Human {
                arm_len: 1.2,
                leg_len: 0.62,
                torso_r: 0.2,
                ..h
            },
        ),
        12 => humanoid(
            "alien",
            &Human {
                head: 0.2,
                arm_r: 0.06,
                leg_r: 0.07,
                torso_r: 0.14,
                ..h
            },
        ),
        13 => humanoid("devil", &Human { tail: 0.7, ..h }),
        14 => quadruped(
            "cat",
            &Quad {
                body_len: 0.95,
                body_r: 0.17,
                leg_r: 0.065,
                leg_len: 0.5,
                tail_len: 0.9,
                tail_r: 0.055,
                snout: 0.14,
                ears: 0.14,
                ..q
            },
        ),
        15 => quadruped(
            "horse",
            &Quad {
                body_len: 1.2,
                body_r: 0.24,
                leg_len: 0.95,
                neck_len: 0.55,
                neck_angle: 0.9,
                snout: 0.4,
                head_r: 0.12,
                ..q
            },
        ),
        16 => quadruped(
            "giraffe",
            &Quad {
                body_len: 1.0,
                leg_len: 1.05,
                neck_len: 1.0,
                neck_angle: 1.15,
                neck_r: 0.08,
                snout: 0.28,
                head_r: 0.1,
                ..q
            },
        ),
        17 => quadruped(
            "elephant",
            &Quad {
                body_len: 1.1,
                body_r: 0.34,
                leg_r: 0.12,
                leg_len: 0.7,
                neck_len: 0.12,
                head_r: 0.24,
                snout: 0.12,
                trunk: 0.7,
                ears: 0.22,
                tail_len: 0.3,
                ..q
            },
        ),
        18 => quadruped(
            "cow",
            &Quad {
                body_len: 1.2,
                body_r: 0.3,
                leg_r: 0.1,
                leg_len: 0.6,
                snout: 0.25,
                head_r: 0.15,
                ..q
            },
        ),
        19 => quadruped(
            "pig",
            &Quad {
                body_len: 1.0,
                body_r: 0.3,
                leg_r: 0.1,
                leg_len: 0.42,
                neck_len: 0.1,
                snout: 0.22,
                head_r: 0.19,
                tail_len: 0.55,
                tail_r: 0.055,
                ..q
            },
        ),
        20 => quadruped(
            "camel",
            &Quad {
                body_len: 1.1,
                leg_len: 1.0,
                neck_len: 0.6,
                neck_angle: 0.5,
                humps: 2,
                ..q
            },
        ),
        21 => quadruped(
            "lizard",
            &Quad {
                body_len: 1.0,
                body_r: 0.15,
                leg_r: 0.07,
                leg_len: 0.4,
                sprawl: true,
                neck_len: 0.12,
                neck_angle: 0.0,
                tail_len: 1.0,
                tail_r: 0.08,
                ..q
            },
        ),
        22 => quadruped(
            "crocodile",
            &Quad {
                body_len: 1.2,
                body_r: 0.18,
                leg_r: 0.08,
                leg_len: 0.35,
                sprawl: true,
                neck_len: 0.12,
                neck_angle: 0.0,
                snout: 0.6,
                tail_len: 1.2,
                tail_r: 0.1,
                ..q
            },
        ),
        23 => centaur("centaur"),
        24 => insect("ant", 0.16, 0.15, 0.24, 0.7, 0.06, true),
        25 => insect("beetle", 0.14, 0.26, 0.3, 0.5, 0.07, false),
        26 => insect("cricket", 0.13, 0.14, 0.2, 1.0, 0.06, true),
        27 => spider("spider", 0.26, 0.24, 1.0, 0.065, 0, false),
        28 => spider("scorpion", 0.22, 0.16, 0.75, 0.06, 5, true),
        29 => crab("crab"),
        30 => tentacled("squid", 10, 4, 0.3, 0.1, 0.55, true),
        31 => tentacled("jellyfish", 8, 4, 0.42, 0.075, 0.5, false),
        32 => starfish("brittlestar", 5, 0.8, 0.085, 5),
        33 => bird("bird2", 0.6, 0.75, 0.07),
        34 => bat("bat"),
        35 => dragon("dragon"),
        36 => snake("snake2", 16, 0.095, 0.26),
        37 => snake("worm", 8, 0.17, 0.3),
        38 => caterpillar("caterpillar"),
        39 => hand("hand4", 4, 0.135, 0.9),
        40 => hand("claw", 3, 0.13, 1.25),
        41 => scissors("scissors"),
        42 => compass("compass", 1.3, 0.07, 0.5),
        43 => compass("tongs", 1.6, 0.08, 0.25),
        44 => chain("chain5", 5),
        45 => chain("chain7", 7),
        46 => lamp("lamp"),
        47 => robot_arm("robotarm"),
        48 => flower("flower"),
        49 => tree("tree"),
        _ => unreachable!("i % NUM_CLASSES < NUM_CLASSES"),
    }
}

const X: V3 = [1.0, 0.0, 0.0];
const Y: V3 = [0.0, 1.0, 0.0];
const Z: V3 = [0.0, 0.0, 1.0];
const BLEND: f64 = 0.03;

fn taper(r0: f64, r1: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| r0 + (r1 - r0) * i as f64 / n as f64)
        .collect()
}

/// Humanoid proportions.
#[derive(Clone, Copy)]
struct Human {
    head: f64,
    torso_r: f64,
    torso_len: f64,
    arm_len: f64,
    arm_r: f64,
    leg_len: f64,
    leg_r: f64,
    tail: f64,
}

impl Default for Human {
    fn default() -> Self {
        Human {
            head: 0.15,
            torso_r: 0.18,
            torso_len: 0.5,
            arm_len: 0.85,
            arm_r: 0.075,
            leg_len: 0.9,
            leg_r: 0.09,
            tail: 0.0,
        }
    }
}

fn humanoid(name: &str, p: &Human) -> BodyPlan {
    let mut b = BodyPlan::new(name, "humanoid", BLEND);
    let hz = p.leg_len + 0.05;
    let root = b.add(
        "hips",
        None,
        [0.0, 0.0, hz],
        Z,
        X,
        0.18,
        (p.torso_r * 0.95, p.torso_r),
        FIXED,
    );
    let spine = b.add(
        "spine",
        Some(root),
        [0.0, 0.0, hz + 0.18],
        Z,
        X,
        p.torso_len,
        (p.torso_r, p.torso_r * 1.1),
        sym(0.3, 0.3, 0.4),
    );
    let top = hz + 0.18 + p.torso_len;
    let neck = b.add(
        "neck",
        Some(spine),
        [0.0, 0.0, top],
        Z,
        X,
        0.1 + p.head * 0.4,
        (0.06, 0.06),
        sym(0.4, 0.4, 0.8),
    );
    b.ball_w(neck, [0.0, 0.02, top + 0.1 + p.head * 1.2], p.head);
    let mut hands = Vec::new();
    let mut shins = Vec::new();
    let mut thighs = Vec::new();
    for s in [-1.0f64, 1.0] {
        let sh = [s * (p.torso_r * 1.1 + p.arm_r * 0.4), 0.0, top - 0.06];
        let l = p.arm_len;
        let arm = b.limb(
            if s < 0.0 { "larm" } else { "rarm" },
            spine,
            sh,
            &[[s * 0.3, 0.0, -1.0]],
            X,
            &[0.45 * l, 0.4 * l, 0.15 * l],
            &[
                p.arm_r * 1.1,
                p.arm_r,
                p.arm_r * 0.85,
                p.arm_r * 0.95,
                p.arm_r * 0.85,
            ],
            &[
                sym(0.9, 0.5, 0.6),
                hinge(-1.9, 0.0, 0.4),
                sym(0.4, 0.3, 0.4),
            ],
        );
        hands.push(arm[2]);
        let hip = [s * (p.leg_r * 1.3 + BLEND), 0.0, hz];
        let leg = b.limb(
            if s < 0.0 { "lleg" } else { "rleg" },
            root,
            hip,
            &[[0.0, 0.0, -1.0]],
            X,
            &[0.5 * p.leg_len, 0.45 * p.leg_len],
            &[p.leg_r, p.leg_r * 0.85, p.leg_r * 0.7],
            &[sym(0.8, 0.3, 0.3), hinge(0.0, 1.6, 0.1)],
        );
        let tip = b.tip_w(leg[1]);
        let foot = b.add(
            "foot",
            Some(leg[1]),
            tip,
            [0.0, 1.0, -0.2],
            X,
            0.1 + p.leg_r,
            (p.leg_r * 0.7, p.leg_r * 0.6),
            sym(0.3, 0.1, 0.1),
        );
        thighs.push(leg[0]);
        shins.push(leg[1]);
        let _ = foot;
    }
    if p.tail > 0.0 {
        let t = b.limb(
            "tail",
            root,
            [0.0, -p.torso_r * 0.7, hz + 0.05],
            &[[0.0, -1.0, -0.6], [0.0, -1.0, 0.3]],
            X,
            &[p.tail / 3.0; 3],
            &taper(0.06, 0.045, 3),
            &[sym(0.5, 0.5, 0.3)],
        );
        b.contact(t[2], 3, thighs[1]);
    }
    b.contact(hands[0], 3, thighs[0]);
    b.contact(hands[1], 3, thighs[1]);
    b.contact(hands[0], 3, neck);
    b.contact(shins[0], 2, shins[1]);
    b
}

/// Quadruped proportions.
#[derive(Clone, Copy)]
struct Quad {
    body_len: f64,
    body_r: f64,
    leg_len: f64,
    leg_r: f64,
    neck_len: f64,
    neck_r: f64,
    neck_angle: f64,
    head_r: f64,
    snout: f64,
    tail_len: f64,
    tail_r: f64,
    ears: f64,
    trunk: f64,
    humps: usize,
    sprawl: bool,
}

impl Default for Quad {
    fn default() -> Self {
        Quad {
            body_len: 0.9,
            body_r: 0.2,
            leg_len: 0.55,
            leg_r: 0.08,
            neck_len: 0.25,
            neck_r: 0.09,
            neck_angle: 0.7,
            head_r: 0.13,
            snout: 0.22,
            tail_len: 0.4,
            tail_r: 0.06,
            ears: 0.0,
            trunk: 0.0,
            humps: 0,
            sprawl: false,
        }
    }
}

/// Body, legs, neck and head of a quadruped; returns (plan, body, neck, legs' first bones).
fn quad_base(name: &str, family: &str, p: &Quad) -> (BodyPlan, usize, usize, Vec<Vec<usize>>) {
    let mut b = BodyPlan::new(name, family, BLEND);
    let hz = p.leg_len + p.body_r * 0.4;
    let l = p.body_len;
    let body = b.add(
        "body",
        None,
        [0.0, 0.0, hz],
        X,
        Y,
        l,
        (p.body_r, p.body_r * 1.05),
        FIXED,
    );
    for k in 0..p.humps {
        let x = l * (0.3 + 0.35 * k as f64);
        b.ball_w(body, [x, 0.0, hz + p.body_r * 0.8], p.body_r * 0.55);
    }
    let mut legs = Vec::new();
    for (x, front) in [(0.08 * l, false), (0.92 * l, true)] {
        for s in [-1.0f64, 1.0] {
            let at = [x, s * p.body_r * 0.55, hz - p.body_r * 0.3];
            let dirs: Vec<V3> = if p.sprawl {
                vec![[0.0, s, -0.3], [0.0, 0.2 * s, -1.0]]
            } else {
                vec![[0.0, 0.0, -1.0]]
            };
            let knee = if front {
                hinge(-1.3, 0.1, 0.1)
            } else {
                hinge(-0.1, 1.3, 0.1)
            };
            let lens = if p.sprawl {
                [0.5 * p.leg_len, 0.7 * p.leg_len]
            } else {
                [0.5 * p.leg_len, 0.5 * p.leg_len]
            };
            let leg = b.limb(
                "leg",
                body,
                at,
                &dirs,
                Y,
                &lens,
                &[p.leg_r, p.leg_r * 0.85, p.leg_r * 0.75],
                &[[[-0.6, 0.6], [-0.2, 0.2], [-0.2, 0.2]], knee],
            );
            legs.push(leg);
        }
    }
    let a = p.neck_angle;
    let neck = b.add(
        "neck",
        Some(body),
        [l, 0.0, hz + 0.3 * p.body_r],
        [a.cos(), 0.0, a.sin()],
        Y,
        p.neck_len,
        (p.neck_r * 1.2, p.neck_r),
        sym(0.6, 0.6, 0.4),
    );
    (b, body, neck, legs)
}

fn quad_head(b: &mut BodyPlan, neck: usize, p: &Quad) -> usize {
    let nt = b.tip_w(neck);
    let head = b.add(
        "head",
        Some(neck),
        nt,
        [1.0, 0.0, -0.25],
        Y,
        p.snout,
        (p.head_r, p.head_r * 0.6),
        sym(0.4, 0.3, 0.3),
    );
    if p.ears > 0.0 {
        for s in [-1.0f64, 1.0] {
            let base = add(nt, [0.0, s * p.head_r * 0.5, p.head_r * 0.6]);
            let tip = add(base, scale(normalize([-0.4, s * 0.7, 1.0]), p.ears));
            b.cone_w(head, base, tip, 0.055, 0.05);
        }
    }
    if p.trunk > 0.0 {
        let ht = b.tip_w(head);
        b.limb(
            "trunk",
            head,
            ht,
            &[[0.3, 0.0, -1.0]],
            Y,
            &[p.trunk / 3.0; 3],
            &taper(p.head_r * 0.5, 0.055, 3),
            &[sym(0.6, 0.6, 0.3)],
        );
    }
    head
}

fn quad_tail(b: &mut BodyPlan, body: usize, p: &Quad) -> Option<usize> {
    if p.tail_len <= 0.0 {
        return None;
    }
    let hz = p.leg_len + p.body_r * 0.4;
    let n = if p.tail_len > 0.6 { 4 } else { 3 };
    let t = b.limb(
        "tail",
        body,
        [0.0, 0.0, hz + 0.2 * p.body_r],
        &[[-1.0, 0.0, 0.2]],
        Y,
        &vec![p.tail_len / n as f64; n],
        &taper(p.tail_r, p.tail_r * 0.75, n),
        &[sym(0.5, 0.6, 0.2)],
    );
    t.last().copied()
}

fn quadruped(name: &str, p: &Quad) -> BodyPlan {
    let (mut b, body, neck, legs) = quad_base(name, "quadruped", p);
    let head = quad_head(&mut b, neck, p);
    if let Some(t) = quad_tail(&mut b, body, p) {
        let n = if p.tail_len > 0.6 { 4 } else { 3 };
        b.contact(t, n, legs[0][1]);
    }
    b.contact(head, 2, legs[2][0]);
    b.contact(legs[2][1], 2, legs[3][1]);
    b.contact(legs[0][1], 2, legs[2][1]);
    b
}

fn centaur(name: &str) -> BodyPlan {
    let p = Quad {
        neck_len: 0.5,
        neck_angle: 1.35,
        neck_r: 0.14,
        ..Quad::default()
    };
    let (mut b, body, neck, legs) = quad_base(name, "centaur", &p);
    let nt = b.tip_w(neck);
    let head = b.add(
        "head",
        Some(neck),
        nt,
        Z,
        Y,
        0.1,
        (0.06, 0.06),
        sym(0.4, 0.4, 0.6),
    );
    b.ball_w(head, add(nt, [0.0, 0.0, 0.25]), 0.13);
    let mut hands = Vec::new();
    for s in [-1.0f64, 1.0] {
        let at = add(nt, [0.0, s * 0.17, -0.06]);
        let arm = b.limb(
            "arm",
            neck,
            at,
            &[[0.2, s * 0.3, -1.0]],
            Y,
            &[0.32, 0.3],
            &[0.075, 0.07, 0.06],
            &[sym(0.9, 0.5, 0.5), hinge(-1.8, 0.0, 0.3)],
        );
        hands.push(arm[1]);
    }
    quad_tail(&mut b, body, &p);
    b.contact(hands[0], 2, hands[1]);
    b.contact(hands[0], 2, legs[2][0]);
    b
}

fn insect(
    name: &str,
    head_r: f64,
    thorax_r: f64,
    abdomen_r: f64,
    leg_len: f64,
    leg_r: f64,
    antennae: bool,
) -> BodyPlan {
    let mut b = BodyPlan::new(name, "hexapod", BLEND);
    let hz = leg_len * 0.5;
    let tl = 0.45;
    let thorax = b.add(
        "thorax",
        None,
        [0.0, 0.0, hz],
        X,
        Y,
        tl,
        (thorax_r, thorax_r),
        FIXED,
    );
    let abd = b.add(
        "abdomen",
        Some(thorax),
        [0.0, 0.0, hz],
        [-1.0, 0.0, 0.15],
        Y,
        0.35 + abdomen_r,
        (thorax_r * 0.7, abdomen_r),
        sym(0.3, 0.3, 0.2),
    );
    let at = b.tip_w(abd);
    b.ball_w(abd, at, abdomen_r);
    let head = b.add(
        "head",
        Some(thorax),
        [tl, 0.0, hz],
        [1.0, 0.0, 0.1],
        Y,
        0.05 + head_r,
        (thorax_r * 0.6, head_r * 0.9),
        sym(0.3, 0.3, 0.3),
    );
    let ht = b.tip_w(head);
    b.ball_w(head, ht, head_r);
    let mut legs = Vec::new();
    for k in 0..3 {
        let x = tl * (0.1 + 0.4 * k as f64);
        for s in [-1.0f64, 1.0] {
            let fwd = (k as f64 - 1.0) * 0.6;
            let leg = b.limb(
                "leg",
                thorax,
                [x, s * thorax_r * 0.5, hz],
                &[[fwd, s, 0.7], [fwd * 0.6, s * 0.5, -1.0]],
                [1.0, 0.0, 0.0],
                &[0.4 * leg_len, 0.6 * leg_len],
                &[leg_r, leg_r * 0.9, leg_r * 0.75],
                &[sym(0.35, 0.35, 0.2), sym(0.4, 0.2, 0.1)],
            );
            legs.push(leg);
        }
    }
    if antennae {
        for s in [-1.0f64, 1.0] {
            let a = add(ht, [0.0, s * head_r * 0.4, head_r * 0.6]);
            b.limb(
                "antenna",
                head,
                a,
                &[[0.6, s * 0.5, 0.7]],
                Y,
                &[0.22, 0.22],
                &[0.045, 0.04, 0.035],
                &[sym(0.4, 0.4, 0.2)],
            );
        }
    }
    b.contact(legs[0][1], 2, legs[2][1]);
    b.contact(legs[5][1], 2, legs[3][1]);
    b
}

fn spider(
    name: &str,
    ceph_r: f64,
    abd_r: f64,
    leg_len: f64,
    leg_r: f64,
    tail: usize,
    claws: bool,
) -> BodyPlan {
    let family = if tail > 0 { "scorpion" } else { "arachnid" };
    let mut b = BodyPlan::new(name, family, BLEND);
    let hz = leg_len * 0.45;
    let ceph = b.add(
        "ceph",
        None,
        [0.0, 0.0, hz],
        X,
        Y,
        ceph_r,
        (ceph_r, ceph_r * 0.9),
        FIXED,
    );
    let abd = b.add(
        "abdomen",
        Some(ceph),
        [0.0, 0.0, hz],
        [-1.0, 0.0, 0.1],
        Y,
        abd_r * 1.2,
        (ceph_r * 0.6, abd_r),
        sym(0.3, 0.3, 0.2),
    );
    let at = b.tip_w(abd);
    b.ball_w(abd, at, abd_r);
    let mut legs = Vec::new();
    for k in 0..4 {
        let ang = -0.9 + 0.6 * k as f64;
        for s in [-1.0f64, 1.0] {
            let (c, sn) = (ang.cos(), ang.sin());
            let out = [-sn, s * c, 0.0];
            let at = [
                ceph_r * 0.5 + ceph_r * 0.4 * (1.5 - k as f64) * 0.3,
                s * ceph_r * 0.5,
                hz,
            ];
            let leg = b.limb(
                "leg",
                ceph,
                at,
                &[
                    add(out, [0.0, 0.0, 0.9]),
                    add(out, [0.0, 0.0, 0.0]),
                    add(scale(out, 0.3), [0.0, 0.0, -1.0]),
                ],
                Z,
                &[0.3 * leg_len, 0.35 * leg_len, 0.45 * leg_len],
                &taper(leg_r, leg_r * 0.75, 3),
                &[
                    sym(0.25, 0.3, 0.1),
                    sym(0.3, 0.15, 0.1),
                    sym(0.3, 0.15, 0.1),
                ],
            );
            legs.push(leg);
        }
    }
    if claws {
        for s in [-1.0f64, 1.0] {
            let c = b.limb(
                "claw",
                ceph,
                [ceph_r * 0.9, s * ceph_r * 0.4, hz],
                &[[1.0, s * 0.5, 0.1], [1.0, -s * 0.3, 0.0]],
                Z,
                &[0.3, 0.3],
                &[0.07, 0.07, 0.09],
                &[sym(0.4, 0.4, 0.2)],
            );
            let t = b.tip_w(c[1]);
            b.cone_w(c[1], t, add(t, [0.2, s * 0.05, 0.0]), 0.08, 0.045);
        }
    }
    if tail > 0 {
        let t = b.limb(
            "tail",
            abd,
            add(at, [-abd_r * 0.8, 0.0, 0.0]),
            &[[-1.0, 0.0, 0.6], [0.0, 0.0, 1.0], [1.0, 0.0, 0.5]],
            Y,
            &vec![0.2; tail],
            &taper(0.085, 0.06, tail),
            &[sym(0.35, 0.2, 0.1)],
        );
        b.contact(*t.last().unwrap_or(&abd), tail, legs[0][2]);
    }
    b.contact(legs[0][2], 3, legs[2][2]);
    b.contact(legs[7][2], 3, legs[5][2]);
    b
}

fn crab(name: &str) -> BodyPlan {
    let mut plan = BodyPlan::new(name, "crab", BLEND);
    let hz = 0.35;
    let body = plan.add(
        "body",
        None,
        [0.0, -0.35, hz],
        Y,
        X,
        0.7,
        (0.26, 0.26),
        FIXED,
    );
    let mut legs = Vec::new();
    for k in 0..4 {
        for s in [-1.0f64, 1.0] {
            let y = -0.3 + 0.2 * k as f64;
            let leg = plan.limb(
                "leg",
                body,
                [s * 0.15, y, hz],
                &[[s, -0.3 + 0.2 * k as f64, 0.8], [s, 0.0, -0.9]],
                Y,
                &[0.3, 0.4],
                &[0.065, 0.06, 0.05],
                &[sym(0.3, 0.3, 0.1)],
            );
            legs.push(leg);
        }
    }
    let mut claws = Vec::new();
    for s in [-1.0f64, 1.0] {
        let c = plan.limb(
            "claw",
            body,
            [s * 0.15, 0.3, hz],
            &[[s * 0.6, 1.0, 0.2], [-s * 0.3, 1.0, 0.0]],
            Z,
            &[0.28, 0.25],
            &[0.075, 0.07, 0.11],
            &[sym(0.4, 0.4, 0.2)],
        );
        let t = plan.tip_w(c[1]);
        plan.cone_w(c[1], t, add(t, [0.0, 0.22, 0.0]), 0.11, 0.05);
        claws.push(c[1]);
    }
    plan.contact(claws[0], 2, claws[1]);
    plan.contact(legs[0][1], 2, legs[2][1]);
    plan
}

fn tentacled(
    name: &str,
    arms: usize,
    segs: usize,
    head_r: f64,
    arm_r: f64,
    arm_len: f64,
    mantle: bool,
) -> BodyPlan {
    let mut b = BodyPlan::new(name, "tentacled", BLEND);
    let hz = arm_len * 0.9;
    let head = b.add(
        "head",
        None,
        [0.0, 0.0, hz],
        Z,
        X,
        if mantle { 0.7 } else { head_r * 0.6 },
        (head_r, if mantle { head_r * 0.5 } else { head_r * 0.9 }),
        FIXED,
    );
    let mut ts = Vec::new();
    for k in 0..arms {
        let a = std::f64::consts::TAU * k as f64 / arms as f64;
        let out = [a.cos(), a.sin(), 0.0];
        let at = add([0.0, 0.0, hz - head_r * 0.5], scale(out, head_r * 0.5));
        let long = mantle && k < 2;
        let len = if long { arm_len * 1.5 } else { arm_len };
        let t = b.limb(
            "arm",
            head,
            at,
            &[add(out, [0.0, 0.0, -0.8]), add(out, [0.0, 0.0, -1.2])],
            [-a.sin(), a.cos(), 0.0],
            &vec![len / segs as f64; segs],
            &taper(arm_r, arm_r * 0.6, segs),
            &[sym(0.45, 0.25, 0.2)],
        );
        ts.push(t);
    }
    let last = segs - 1;
    b.contact(ts[0][last], segs, ts[arms / 2][segs / 2]);
    b.contact(ts[1][last], segs, ts[arms - 1][last]);
    b.contact(ts[0][last], segs, ts[1][segs / 2]);
    b.contact(ts[2][last], segs, ts[3][last]);
    b.amplitude = 0.8;
    b
}

fn starfish(name: &str, arms: usize, arm_len: f64, arm_r: f64, segs: usize) -> BodyPlan {
    let mut b = BodyPlan::new(name, "starfish", BLEND);
    let disc = b.add(
        "disc",
        None,
        [0.0, 0.0, -arm_r * 0.3],
        Z,
        X,
        arm_r * 0.6,
        (arm_r * 1.9, arm_r * 1.6),
        FIXED,
    );
    let mut ts = Vec::new();
    for k in 0..arms {
        let a = std::f64::consts::TAU * k as f64 / arms as f64;
        let out = [a.cos(), a.sin(), 0.0];
        let t = b.limb(
            "arm",
            disc,
            scale(out, arm_r),
            &[out],
            Z,
            &vec![arm_len / segs as f64; segs],
            &taper(arm_r * 1.2, arm_r * 0.55, segs),
            &[sym(0.45, 0.25, 0.3)],
        );
        ts.push(t);
    }
    b.contact(ts[0][segs - 1], segs, ts[1][segs - 1]);
    b.contact(ts[2][segs - 1], segs, ts[0][segs / 2]);
    b
}

fn bird(name: &str, neck_len: f64, leg_len: f64, leg_r: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "bird", BLEND);
    let hz = leg_len + 0.15;
    let body = b.add(
        "body",
        None,
        [-0.3, 0.0, hz],
        [1.0, 0.0, 0.25],
        Y,
        0.6,
        (0.17, 0.22),
        FIXED,
    );
    let front = b.tip_w(body);
    let neck = b.add(
        "neck",
        Some(body),
        front,
        [0.4, 0.0, 1.0],
        Y,
        neck_len,
        (0.1, 0.075),
        sym(0.6, 0.5, 0.5),
    );
    let nt = b.tip_w(neck);
    let head = b.add(
        "head",
        Some(neck),
        nt,
        X,
        Y,
        0.15,
        (0.11, 0.1),
        sym(0.5, 0.4, 0.5),
    );
    let ht = b.tip_w(head);
    b.cone_w(head, ht, add(ht, [0.2, 0.0, -0.03]), 0.07, 0.05);
    let mut wings = Vec::new();
    let mut legs = Vec::new();
    for s in [-1.0f64, 1.0] {
        let w = b.limb(
            "wing",
            body,
            [0.05, s * 0.15, hz + 0.12],
            &[[-0.3, s, 0.2], [-0.5, s, 0.0]],
            X,
            &[0.35, 0.35, 0.3],
            &[0.085, 0.075, 0.065, 0.05],
            &[sym(0.5, 0.4, 0.3), sym(0.6, 0.3, 0.2)],
        );
        wings.push(w[2]);
        let l = b.limb(
            "leg",
            body,
            [0.0, s * 0.09, hz - 0.12],
            &[[0.1, 0.0, -1.0]],
            Y,
            &[leg_len * 0.5, leg_len * 0.5],
            &[leg_r, leg_r * 0.85, leg_r * 0.8],
            &[sym(0.5, 0.2, 0.2), hinge(-1.2, 0.0, 0.1)],
        );
        let t = b.tip_w(l[1]);
        b.cone_w(
            l[1],
            t,
            add(t, [0.18, s * 0.03, 0.0]),
            leg_r * 0.8,
            leg_r * 0.7,
        );
        legs.push(l[1]);
    }
    b.cone_w(body, [-0.3, 0.0, hz], [-0.6, 0.0, hz - 0.05], 0.12, 0.07);
    b.contact(wings[0], 3, legs[0]);
    b.contact(head, 2, wings[1]);
    b.contact(wings[0], 3, wings[1]);
    b
}

fn bat(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "bat", BLEND);
    let body = b.add(
        "body",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.45,
        (0.14, 0.16),
        FIXED,
    );
    b.ball_w(body, [0.0, 0.0, 0.6], 0.12);
    for s in [-1.0f64, 1.0] {
        b.cone_w(body, [0.0, 0.0, 0.66], [s * 0.08, 0.0, 0.82], 0.05, 0.04);
    }
    let mut tips = Vec::new();
    for s in [-1.0f64, 1.0] {
        let arm = b.limb(
            "arm",
            body,
            [s * 0.14, 0.0, 0.38],
            &[[s, 0.0, 0.3]],
            Y,
            &[0.35, 0.35],
            &[0.07, 0.06, 0.055],
            &[sym(0.6, 0.4, 0.3), hinge(-1.0, 0.3, 0.2)],
        );
        let t = b.tip_w(arm[1]);
        for (k, d) in [[s, 0.0, 0.6], [s, 0.0, 0.0], [s, 0.0, -0.6]]
            .iter()
            .enumerate()
        {
            let f = b.limb(
                &format!("finger{k}"),
                arm[1],
                t,
                &[*d],
                Y,
                &[0.3, 0.25],
                &[0.05, 0.045, 0.04],
                &[sym(0.3, 0.2, 0.1)],
            );
            tips.push(f[1]);
        }
        b.limb(
            "leg",
            body,
            [s * 0.07, 0.0, 0.0],
            &[[s * 0.4, 0.0, -1.0]],
            Y,
            &[0.22, 0.2],
            &[0.055, 0.05, 0.045],
            &[sym(0.5, 0.3, 0.2)],
        );
    }
    b.contact(tips[0], 2, tips[1]);
    b.contact(tips[3], 2, tips[4]);
    b
}

fn dragon(name: &str) -> BodyPlan {
    let p = Quad {
        body_len: 1.0,
        tail_len: 0.9,
        tail_r: 0.08,
        neck_len: 0.45,
        ..Quad::default()
    };
    let (mut b, body, neck, legs) = quad_base(name, "dragon", &p);
    quad_head(&mut b, neck, &p);
    quad_tail(&mut b, body, &p);
    let hz = p.leg_len + p.body_r * 0.4;
    let mut wings = Vec::new();
    for s in [-1.0f64, 1.0] {
        let w = b.limb(
            "wing",
            body,
            [0.6, s * 0.15, hz + 0.15],
            &[[0.0, s, 0.6], [-0.4, s, 0.0]],
            X,
            &[0.35, 0.35, 0.3],
            &[0.08, 0.07, 0.06, 0.05],
            &[sym(0.5, 0.4, 0.3)],
        );
        wings.push(w[2]);
    }
    b.contact(wings[0], 3, wings[1]);
    b.contact(wings[0], 3, legs[0][0]);
    b
}

fn snake(name: &str, segs: usize, r: f64, seg_len: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "snake", BLEND);
    let root = b.add(
        "s0",
        None,
        [0.0, 0.0, 0.0],
        X,
        Z,
        seg_len,
        (r * 0.6, r),
        FIXED,
    );
    let body = b.limb(
        "s",
        root,
        [seg_len, 0.0, 0.0],
        &[X],
        Z,
        &vec![seg_len; segs - 1],
        &{
            let mut v = vec![r; segs];
            v[segs - 1] = r * 1.25;
            v
        },
        &[sym(0.3, 0.45, 0.2)],
    );
    let last = *body.last().unwrap_or(&root);
    let t = b.tip_w(last);
    b.ball_w(last, t, r * 1.3);
    b.contact(last, segs.min(10), root);
    b.contact(last, segs - 1, body[segs / 3]);
    b.amplitude = 0.8;
    b
}

fn caterpillar(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "snake", BLEND);
    let root = b.add("s0", None, [0.0, 0.0, 0.2], X, Z, 0.22, (0.14, 0.15), FIXED);
    let body = b.limb(
        "s",
        root,
        [0.22, 0.0, 0.2],
        &[X],
        Z,
        &[0.22; 7],
        &[0.15; 8],
        &[sym(0.3, 0.4, 0.2)],
    );
    for (k, &s) in body.iter().enumerate().step_by(2) {
        let p = b.rest_frame(s).0;
        for side in [-1.0f64, 1.0] {
            b.cone_w(s, p, add(p, [0.0, side * 0.12, -0.17]), 0.07, 0.06);
        }
        let _ = k;
    }
    let t = b.tip_w(body[6]);
    b.ball_w(body[6], t, 0.17);
    b.contact(body[6], 7, root);
    b
}

fn hand(name: &str, fingers: usize, r: f64, finger_len: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "hand", BLEND);
    let palm = b.add("palm", None, [0.0, 0.0, 0.0], Z, X, 0.7, (0.2, 0.2), FIXED);
    let gap = 2.0 * r + 0.06;
    let x0 = -gap * (fingers as f64 - 1.0) / 2.0;
    let mut tips = Vec::new();
    for k in 0..fingers {
        let x = x0 + gap * k as f64;
        b.cone_w(palm, [x * 0.4, 0.0, 0.1], [x, 0.0, 0.75], r * 1.5, r * 1.2);
        let len = finger_len * (1.0 - 0.15 * ((k as f64 - (fingers as f64 - 1.0) * 0.6).abs()));
        let f = b.limb(
            "finger",
            palm,
            [x, 0.0, 0.75],
            &[Z],
            X,
            &[0.4 * len, 0.33 * len, 0.27 * len],
            &taper(r, r * 0.8, 3),
            &[
                [[-1.3, 0.2], [-0.06, 0.06], [-0.05, 0.05]],
                hinge(-1.5, 0.0, 0.03),
            ],
        );
        tips.push(f[2]);
    }
    let th = b.limb(
        "thumb",
        palm,
        [x0 - r, 0.0, 0.3],
        &[[-1.0, -0.5, 0.8], [-0.3, -0.6, 1.0]],
        X,
        &[0.3, 0.28, 0.22],
        &taper(r * 1.15, r * 0.85, 3),
        &[sym(0.6, 0.5, 0.3), hinge(-1.0, 0.2, 0.1)],
    );
    b.contact(tips[0], 3, th[2]);
    b.contact(tips[1.min(fingers - 1)], 3, th[2]);
    b
}

fn pliers(name: &str, r: f64, len: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "pliers", BLEND);
    let a = b.add(
        "jaw_a",
        None,
        [0.0, 0.0, 0.0],
        [1.0, 0.07, 0.0],
        Z,
        0.5 * len,
        (r * 1.1, r * 0.6),
        FIXED,
    );
    let ah = b.limb(
        "handle_a",
        a,
        [0.0, 0.0, 0.0],
        &[[-0.5, -0.2, 0.0], [-0.6, 0.08, 0.0]],
        Z,
        &[0.55 * len, 0.6 * len],
        &[r, r * 0.9, r * 0.85],
        &[FIXED],
    );
    let bj = b.add(
        "jaw_b",
        Some(a),
        [0.0, 0.0, 0.0],
        [1.0, -0.07, 0.0],
        Z,
        0.5 * len,
        (r * 1.1, r * 0.6),
        hinge(-0.12, 0.5, 0.0),
    );
    let bh = b.limb(
        "handle_b",
        bj,
        [0.0, 0.0, 0.0],
        &[[-0.5, 0.2, 0.0], [-0.6, -0.08, 0.0]],
        Z,
        &[0.55 * len, 0.6 * len],
        &[r, r * 0.9, r * 0.85],
        &[FIXED],
    );
    b.contact(bh[1], 3, ah[1]);
    b
}

fn scissors(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "scissors", BLEND);
    let r = 0.07;
    let mut ring_bones = Vec::new();
    let mut parent = None;
    for s in [1.0f64, -1.0] {
        let blade = b.add(
            if s > 0.0 { "blade_a" } else { "blade_b" },
            parent,
            [0.0, 0.0, 0.0],
            [1.0, s * 0.06, 0.0],
            Z,
            1.0,
            (r * 1.2, 0.045),
            if parent.is_none() {
                FIXED
            } else {
                hinge(-0.1, 0.6, 0.0)
            },
        );
        let sh_dir = normalize([-1.0, -s * 0.45, 0.0]);
        let shank = b.add(
            "shank",
            Some(blade),
            [0.0, 0.0, 0.0],
            sh_dir,
            Z,
            0.3,
            (r * 1.1, r),
            FIXED,
        );
        let st = b.tip_w(shank);
        let (major, minor) = (0.16, 0.055);
        let c = add(st, scale(sh_dir, major));
        b.ring_w(shank, c, Z, major, minor);
        let far = add(st, scale(sh_dir, 2.0 * major));
        let marker = b.add(
            "ring_edge",
            Some(shank),
            far,
            sh_dir,
            Z,
            0.0,
            (minor, minor),
            FIXED,
        );
        ring_bones.push(marker);
        parent = Some(blade);
    }
    b.contact(ring_bones[1], 3, ring_bones[0]);
    b
}

fn glasses(name: &str, lens_r: f64, temple_len: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "glasses", BLEND);
    let minor = 0.05;
    let bridge = b.add(
        "bridge",
        None,
        [-0.16, 0.0, 0.0],
        X,
        Z,
        0.32,
        (0.05, 0.05),
        FIXED,
    );
    let mut temples = Vec::new();
    for s in [-1.0f64, 1.0] {
        let cx = s * (0.16 + lens_r - minor * 0.5);
        b.ring_w(bridge, [cx, 0.0, 0.0], Y, lens_r, minor);
        let edge = [s * (0.16 + 2.0 * lens_r - minor), 0.0, 0.0];
        let hinge_at = [s * (0.16 + 2.0 * lens_r), 0.15, 0.0];
        b.cone_w(bridge, edge, hinge_at, 0.05, 0.05);
        let lim = if s < 0.0 {
            hinge(-1.3, 0.15, 0.0)
        } else {
            hinge(-0.15, 1.3, 0.0)
        };
        let t = b.add(
            "temple",
            Some(bridge),
            hinge_at,
            Y,
            Z,
            temple_len,
            (0.05, 0.045),
            lim,
        );
        let tt = b.tip_w(t);
        b.add(
            "earpiece",
            Some(t),
            tt,
            [0.0, 0.4, -1.0],
            Z,
            0.2,
            (0.045, 0.045),
            sym(0.1, 0.1, 0.0),
        );
        temples.push(t);
    }
    b.contact(temples[0], 1, temples[1]);
    b.amplitude = 0.8;
    b
}

fn compass(name: &str, leg_len: f64, r: f64, spread: f64) -> BodyPlan {
    let mut b = BodyPlan::new(name, "compass", BLEND);
    let head = b.add(
        "head",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.15,
        (r * 1.6, r * 1.2),
        FIXED,
    );
    let mut legs = Vec::new();
    for s in [-1.0f64, 1.0] {
        // Positive bend opens the left leg and closes the right one.
        let lim: Limits = if s < 0.0 {
            hinge(-0.06, spread, 0.0)
        } else {
            hinge(-spread, 0.06, 0.0)
        };
        // Bowed legs (the lower part turned inwards), so closing them makes the tips meet
        // while the middles stay apart: a loop.
        let l = b.limb(
            "leg",
            head,
            [s * r * 0.5, 0.0, 0.0],
            &[[s * spread * 0.7, 0.0, -1.0], [-s * 0.25, 0.0, -1.0]],
            Y,
            &[leg_len * 0.6, leg_len * 0.4],
            &[r * 1.1, r * 0.9, r * 0.7],
            &[lim, sym(0.1, 0.05, 0.0)],
        );
        legs.push(l[1]);
    }
    b.contact(legs[0], 2, legs[1]);
    b
}

fn chain(name: &str, links: usize) -> BodyPlan {
    let mut b = BodyPlan::new(name, "chain", BLEND);
    let (major, minor) = (0.25, 0.07);
    let step = 2.0 * major - 0.6 * minor;
    let mut parent = None;
    let mut markers = Vec::new();
    let mut x = 0.0;
    for i in 0..links {
        let lim = if parent.is_none() {
            FIXED
        } else {
            sym(0.75, 0.75, 0.4)
        };
        let bone = b.add(
            &format!("link{i}"),
            parent,
            [x, 0.0, 0.0],
            X,
            Y,
            step,
            (0.0, 0.0),
            lim,
        );
        let axis = if i % 2 == 0 { Y } else { Z };
        b.ring_w(bone, [x + step * 0.5, 0.0, 0.0], axis, major, minor);
        let m = b.add(
            "edge",
            Some(bone),
            [x + step * 0.5 + major, 0.0, 0.0],
            X,
            Y,
            0.0,
            (minor, minor),
            FIXED,
        );
        markers.push(m);
        parent = Some(bone);
        x += step;
    }
    let first = b.add(
        "edge0",
        Some(0),
        [step * 0.5 - major, 0.0, 0.0],
        X,
        Y,
        0.0,
        (minor, minor),
        FIXED,
    );
    // Closing the chain into a loop: the last link's far edge onto the first link's near edge.
    b.contact(markers[links - 1], links, first);
    b.contact(markers[links - 1], links, markers[0]);
    b.amplitude = 0.45;
    b
}

fn lamp(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "lamp", BLEND);
    let base = b.add(
        "base",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.08,
        (0.3, 0.28),
        FIXED,
    );
    let arm = b.limb(
        "arm",
        base,
        [0.0, 0.0, 0.08],
        &[[0.3, 0.0, 1.0], [1.0, 0.0, 0.3]],
        Y,
        &[0.8, 0.75],
        &[0.06, 0.055, 0.05],
        &[
            [[-0.6, 0.6], [-0.1, 0.1], [-1.5, 1.5]],
            hinge(-1.5, 0.8, 0.0),
        ],
    );
    let t = b.tip_w(arm[1]);
    let head = b.add(
        "shade",
        Some(arm[1]),
        t,
        [0.4, 0.0, -1.0],
        Y,
        0.35,
        (0.07, 0.2),
        hinge(-0.8, 0.8, 0.3),
    );
    b.contact(head, 3, base);
    b.contact(head, 3, arm[0]);
    b
}

fn robot_arm(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "robotarm", BLEND);
    let base = b.add(
        "base",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.2,
        (0.25, 0.22),
        FIXED,
    );
    let turn = b.add(
        "turret",
        Some(base),
        [0.0, 0.0, 0.2],
        Z,
        X,
        0.15,
        (0.15, 0.15),
        [[0.0, 0.0], [0.0, 0.0], [-3.0, 3.0]],
    );
    let arm = b.limb(
        "arm",
        turn,
        [0.0, 0.0, 0.35],
        &[[0.2, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.0, -0.5]],
        Y,
        &[0.7, 0.6, 0.2],
        &[0.1, 0.085, 0.075, 0.07],
        &[
            hinge(-0.9, 0.9, 0.0),
            hinge(-1.5, 1.0, 0.0),
            [[-1.0, 1.0], [-0.1, 0.1], [-1.5, 1.5]],
        ],
    );
    let t = b.tip_w(arm[2]);
    let mut fingers = Vec::new();
    for s in [-1.0f64, 1.0] {
        let f = b.add(
            "finger",
            Some(arm[2]),
            add(t, [0.0, s * 0.05, 0.0]),
            [1.0, s * 0.6, -0.3],
            Z,
            0.25,
            (0.055, 0.045),
            hinge(-0.4, 0.4, 0.0),
        );
        fingers.push(f);
    }
    b.contact(fingers[0], 4, base);
    b.contact(fingers[1], 3, arm[0]);
    b
}

fn flower(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "flower", BLEND);
    let pot = b.add(
        "root",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.1,
        (0.09, 0.08),
        FIXED,
    );
    let stem = b.limb(
        "stem",
        pot,
        [0.0, 0.0, 0.1],
        &[Z],
        X,
        &[0.45, 0.45, 0.4],
        &[0.075, 0.07, 0.065, 0.06],
        &[sym(0.3, 0.3, 0.3)],
    );
    let top = b.tip_w(stem[2]);
    let head = b.add(
        "head",
        Some(stem[2]),
        top,
        Z,
        X,
        0.08,
        (0.13, 0.13),
        sym(0.4, 0.4, 0.5),
    );
    let ht = b.tip_w(head);
    for k in 0..6 {
        let a = std::f64::consts::TAU * k as f64 / 6.0;
        let out = [a.cos(), a.sin(), 0.25];
        b.add(
            "petal",
            Some(head),
            ht,
            out,
            Z,
            0.35,
            (0.09, 0.06),
            sym(0.3, 0.2, 0.1),
        );
    }
    let mut leaves = Vec::new();
    for (k, s) in [(0usize, 1.0f64), (1, -1.0)] {
        let p = b.rest_frame(stem[k]).0;
        let l = b.limb(
            "leaf",
            stem[k],
            add(p, [0.0, 0.0, 0.2]),
            &[[s, 0.0, 0.6], [s, 0.0, 0.0]],
            Y,
            &[0.25, 0.25],
            &[0.065, 0.08, 0.05],
            &[sym(1.0, 0.7, 0.2)],
        );
        leaves.push(l[1]);
    }
    b.contact(leaves[0], 2, stem[1]);
    b.contact(leaves[1], 2, stem[1]);
    b.contact(leaves[0], 4, stem[2]);
    b.amplitude = 0.6;
    b
}

fn tree(name: &str) -> BodyPlan {
    let mut b = BodyPlan::new(name, "tree", BLEND);
    let trunk = b.add(
        "trunk",
        None,
        [0.0, 0.0, 0.0],
        Z,
        X,
        0.8,
        (0.14, 0.11),
        FIXED,
    );
    let top = b.tip_w(trunk);
    let mut twigs = Vec::new();
    for k in 0..3 {
        let a = std::f64::consts::TAU * k as f64 / 3.0;
        let out = [a.cos(), a.sin(), 1.0];
        let br = b.limb(
            "branch",
            trunk,
            top,
            &[out],
            Z,
            &[0.45, 0.4],
            &[0.1, 0.085, 0.07],
            &[sym(0.35, 0.35, 0.2)],
        );
        let bt = b.tip_w(br[1]);
        for s in [-1.0f64, 1.0] {
            let d = [
                a.cos() - s * 0.6 * a.sin(),
                a.sin() + s * 0.6 * a.cos(),
                0.5,
            ];
            let t = b.add(
                "twig",
                Some(br[1]),
                bt,
                d,
                Z,
                0.3,
                (0.065, 0.055),
                sym(0.4, 0.4, 0.2),
            );
            twigs.push(t);
        }
    }
    b.contact(twigs[0], 3, twigs[3]);
    b.contact(twigs[1], 3, twigs[2]);
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifty_distinct_classes_with_valid_contacts() {
        let names = class_names();
        let mut sorted = names.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), NUM_CLASSES);
        for i in 0..NUM_CLASSES {
            let p = class(i);
            assert!(!p.contacts.is_empty(), "{}", p.name);
            for c in &p.contacts {
                assert!(c.tip < p.bones.len() && c.target < p.bones.len() && c.chain >= 1);
            }
            for (k, bone) in p.bones.iter().enumerate() {
                assert!(bone.parent.is_none_or(|q| q < k), "{} bone {k}", p.name);
            }
        }
    }

    #[test]
    fn families_share_body_plans() {
        assert_eq!(class(1).family, class(7).family);
        assert_ne!(class(1).bones, class(7).bones);
        assert_eq!(class(10).genus, 2);
        assert_eq!(class(41).genus, 2);
        assert_eq!(class(45).genus, 7);
    }
}
