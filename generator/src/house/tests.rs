use super::*;
use evr_core::profile::house_id;
use rayon::prelude::*;

const SEED: u64 = 2019;

/// The navigation check at the profiles' agent (radius 0.2 m, 5 cm cells, 1 m goal radius).
fn nav_ok(h: &HouseSpec) -> std::result::Result<(), String> {
    crate::nav::check_house(h, 0.2, 0.05, 1.0)
}

#[test]
fn same_seed_same_bytes() {
    let a = HouseSpec::generate(SEED, "house-0007", &nav_ok)
        .unwrap()
        .to_json();
    let b = HouseSpec::generate(SEED, "house-0007", &nav_ok)
        .unwrap()
        .to_json();
    assert_eq!(a, b);
    let c = HouseSpec::generate(SEED + 1, "house-0007", &nav_ok)
        .unwrap()
        .to_json();
    assert_ne!(a, c, "another seed gives another house");
    // The JSON round-trips to an equal spec.
    let back = HouseSpec::from_json(&a, std::path::Path::new("x")).unwrap();
    assert_eq!(back.to_json(), a);
}

#[test]
fn bad_ids_are_errors() {
    assert!(HouseSpec::generate(SEED, "house-12", &nav_ok).is_err());
    assert!(HouseSpec::generate(SEED, "../etc", &nav_ok).is_err());
}

#[test]
fn two_hundred_houses_are_valid() {
    let houses: Vec<HouseSpec> = (0..200u64)
        .into_par_iter()
        .map(|i| HouseSpec::generate(SEED, &house_id(i), &nav_ok).unwrap())
        .collect();
    let mut families = std::collections::BTreeSet::new();
    for h in &houses {
        // Re-check from the spec alone: layout and navigation.
        h.check_layout().unwrap_or_else(|e| panic!("{}: {e}", h.id));
        nav_ok(h).unwrap_or_else(|e| panic!("{}: {e}", h.id));
        for c in Category::ALL {
            assert!(h.targets(c).next().is_some(), "{} has no {c}", h.id);
        }
        assert!(h.rooms.len() >= 5);
        for o in &h.objects {
            families.insert(o.family.clone());
        }
        // Every room's interior lies inside the house.
        for r in &h.rooms {
            assert!(h.bounds.contains_rect(&r.interior, 1e-4));
        }
    }
    // ≥ 3 shape families per target category, ≥ 8 clutter kinds.
    for c in Category::ALL {
        let n = families
            .iter()
            .filter(|f| f.starts_with(&format!("{c}/")))
            .count();
        assert!(n >= 3, "{c} has only {n} families");
    }
    let clutter: std::collections::BTreeSet<&str> = houses
        .iter()
        .flat_map(|h| h.objects.iter())
        .filter(|o| o.category().is_none())
        .map(|o| o.kind.name())
        .collect();
    assert!(clutter.len() >= 8, "clutter kinds: {clutter:?}");
}

#[test]
fn scene_has_one_range_per_object() {
    let h = HouseSpec::generate(SEED, "house-0001", &nav_ok).unwrap();
    let s = build_scene(&h);
    assert_eq!(s.objects.len(), h.objects.len() + 3);
    for (o, so) in h.objects.iter().zip(&s.objects) {
        assert_eq!(so.id, o.id());
        assert!(so.index_count > 0);
        // The mesh stays inside the footprint (up to float noise).
        assert!(so.bounds.0.x >= o.footprint.x0 - 1e-3 && so.bounds.1.x <= o.footprint.x1 + 1e-3);
        assert!(so.bounds.0.z >= o.footprint.z0 - 1e-3 && so.bounds.1.z <= o.footprint.z1 + 1e-3);
        assert!(so.bounds.1.y <= o.size[1] + 1e-3);
    }
    assert!(s.triangles() > 1000);
}
