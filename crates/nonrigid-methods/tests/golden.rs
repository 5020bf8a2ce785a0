//! Every implemented run's matrix on a small database of primitives, pinned by hash: the
//! fit/describe split (and any later refactoring) must leave every matrix byte-identical.
//! The pinned hashes were computed by the batch implementation that preceded fit/describe
//! (the same families' `compute`), so a change here is a change of results: if it is meant,
//! say so in the commit and re-pin with `NONRIGID_PRINT_GOLDEN=1`.
//!
//! Meshes: 3 classes x 3 (sphere, torus, cylinder), stretched and moved rigidly, about 400-650
//! vertices; the registry's families with their default parameters except SV-LSF, which runs
//! with `SvLsfParams::small()` (1,000 points, 32 components) to stay fast.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::{cylinder, icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_methods::sv_lsf::{SvLsf, SvLsfParams};
use nonrigid_methods::{Context, ShapeSet};

fn shapes(stretch: f64) -> (ShapeSet, Vec<usize>) {
    let bases = [
        icosphere(3),
        torus(1.0, 0.3, 30, 15),
        cylinder(0.4, 2.0, 24, 16),
    ];
    let mut meshes: Vec<TriMesh> = Vec::new();
    let mut labels = Vec::new();
    for (c, base) in bases.iter().enumerate() {
        for k in 0..3 {
            let mut m = base.clone();
            let sx = 1.0 + stretch * k as f64;
            for p in &mut m.positions {
                *p = [sx * p[1] + 0.3 * k as f64, p[2], p[0]];
            }
            meshes.push(m);
            labels.push(c);
        }
    }
    (ShapeSet::new(meshes), labels)
}

/// The pinned blake3 (first 16 hex digits) of each run's matrix as little-endian f64 bytes.
const GOLDEN: &[(&str, &str)] = &[
    ("SNU_1", "697cf2f3a05e2bb1"),
    ("SNU_2", "5c0f0ac08b667e81"),
    ("ShapeDNA", "53c562a4398f6537"),
    ("D2", "98c8490bed38909a"),
    ("CompactBoFHKS-4D", "25c49c2ea231fffe"),
    ("CompactBoFHKS-5D", "fe4fe0efce19d300"),
    ("CompactBoFHKS-10D", "0bb1d5b2d042a211"),
    ("CompactBoFHKS-19D", "98c3d71046bdc32d"),
    ("FVF-HKS", "d284545d65c444d9"),
    ("FVF-SIHKS", "3a400e32afd92664"),
    ("FVF-WKS", "0f706dbc4a26a47c"),
    ("HKS", "25861ee5f0232a28"),
    ("SA", "57921a0249647694"),
    ("WKS", "b539ada1ddd54559"),
    ("Multi-Feature", "adc73fe4aec92304"),
    ("SG_L1", "98973666d759753c"),
    ("SG_L2", "8bb13a88ed7d0079"),
    ("SG_L3", "967ce8d6efaaa2e2"),
    ("SG_L4", "e816be11efaf64c5"),
    ("SG_L5", "4e56253d073bead3"),
    ("SV-LSF", "8b5f62fdd0338def"),
    ("SV-LSF_kpca50", "018cd68024c52f54"),
];

#[test]
fn every_matrix_is_unchanged() {
    let (db, _) = shapes(0.04);
    let (reference, labels) = shapes(0.07);
    let dir = tempfile::tempdir().unwrap();
    let cache = DiskCache::new(dir.path());
    let mut ctx = Context::plain(&cache, 0);
    ctx.reference = Some((&reference, &labels));
    let mut families = nonrigid_methods::registry::families();
    families.retain(|f| f.id() != "sv_lsf");
    families.push(Box::new(SvLsf {
        params: SvLsfParams::small(),
    }));
    let mut got = Vec::new();
    for f in &families {
        if ![
            "snu",
            "shape_dna",
            "d2",
            "compact_bof_hks",
            "fvf",
            "lai",
            "sg",
            "sv_lsf",
        ]
        .contains(&f.id())
        {
            continue;
        }
        for r in f.compute(&db, f.runs(), &ctx).unwrap() {
            let bytes: Vec<u8> = r.matrix().iter().flat_map(|v| v.to_le_bytes()).collect();
            let h = blake3::hash(&bytes).to_hex()[..16].to_string();
            got.push((r.name.clone(), h));
        }
    }
    if std::env::var("NONRIGID_PRINT_GOLDEN").is_ok() {
        for (n, h) in &got {
            println!("    (\"{n}\", \"{h}\"),");
        }
    }
    assert_eq!(got.len(), GOLDEN.len(), "runs: {got:?}");
    for ((n, h), (gn, gh)) in got.iter().zip(GOLDEN) {
        assert_eq!(
            (n.as_str(), h.as_str()),
            (*gn, *gh),
            "run {n}'s matrix changed"
        );
    }
}
