//! The card of a views dataset (stage 0's data, `evr views`): the same Hugging Face form as a
//! benchmark dataset's card, with one config, `views`, whose only split is `train` — every
//! view is of a training house.
use super::{CITATION, hf_split, size_category};
use evr_core::dense::ViewsInfo;
use evr_core::profile::Split;
use evr_core::shards::TableKind;
use evr_core::shards::manifest::Manifest;
use evr_core::shards::schema::columns::view_columns;
use evr_core::shards::schema::{ViewRecord, hf_yaml_features};
use std::fmt::Write as _;

/// The card's text of a views dataset described by `m` (whose `views` is `info`).
pub fn card(m: &Manifest, info: &ViewsInfo) -> String {
    let files: Vec<_> = m.files_of(TableKind::Views, Split::Train).collect();
    let rows: u64 = files.iter().map(|f| f.rows).sum();
    let bytes: u64 = files.iter().map(|f| f.bytes).sum();
    let p = &m.profile;
    let c = &info.config;
    let mut t = String::from("---\n");
    let _ = writeln!(
        t,
        "pretty_name: \"EVR stage-0 views: dense labels of training houses (profile {})\"",
        p.name
    );
    t.push_str("license:\n- mit\n- apache-2.0\n");
    t.push_str("task_categories:\n- image-segmentation\n- depth-estimation\n");
    t.push_str("tags:\n- embodied-ai\n- synthetic\n- procedurally-generated\n- pretraining\n");
    let _ = writeln!(t, "size_categories:\n- {}", size_category(rows));
    let _ = writeln!(
        t,
        "configs:\n- config_name: views\n  default: true\n  data_files:\n  - split: {}\n    path: views-train-*.parquet",
        hf_split(Split::Train)
    );
    t.push_str("dataset_info:\n- config_name: views\n  features:\n");
    t.push_str(&hf_yaml_features::<ViewRecord>(2));
    let _ = writeln!(
        t,
        "  splits:\n  - name: {}\n    num_bytes: {bytes}\n    num_examples: {rows}\n  download_size: {bytes}\n  dataset_size: {bytes}\n---",
        hf_split(Split::Train)
    );
    let houses = |h: &[String]| match (h.first(), h.last()) {
        (Some(a), Some(b)) => format!("{} houses, {a} … {b}", h.len()),
        _ => "none".into(),
    };
    let _ = write!(
        t,
        "\n# EVR stage-0 views — profile `{name}`\n\n\
         Single frames of the **training houses** of the `evr` regeneration of the Embodied Visual\n\
         Recognition benchmark (Yang et al., arXiv:1904.04404), with the class and the depth of every\n\
         pixel: the data on which `evr train --stage 0` pretrains the perception's backbone, the\n\
         project's stand-in for ImageNet. No view shows a house of the benchmark's val or test split.\n\n\
         - {rows} views, {per} per house, {w}×{h} pixels, {fov}° horizontal field of view, camera\n\
         \x20 {cam_h} m above the floor (profile `{name}`, seed {seed}).\n\
         - Each looks at one object of its house ({share:.0} % of the views at one of the 8 target\n\
         \x20 categories, the others at clutter) from a free floor pose {lo}–{hi} m away, up to\n\
         \x20 {jitter}° off centre, and shows it on at least 0.5 % of the frame.\n\
         - Stage 0 fits on {fit} and validates on {holdout}.\n\n\
         ## Columns\n\n",
        name = p.name,
        per = c.views_per_house,
        w = p.camera.width,
        h = p.camera.height,
        fov = p.camera.hfov_deg,
        cam_h = p.camera.height_m,
        seed = m.seed,
        share = 100.0 * c.target_share,
        lo = c.distance_m[0],
        hi = c.distance_m[1],
        jitter = c.yaw_jitter_deg,
        fit = houses(&info.fit_houses),
        holdout = houses(&info.holdout_houses),
    );
    t.push_str(&super::columns_table(&view_columns()));
    let _ = write!(
        t,
        "\n## Loading\n\n```python\nimport datasets, numpy as np\n\
         ds = datasets.load_dataset(\"path/to/this/folder\", \"views\", split=\"train\")\n\
         labels = np.array(ds[0][\"labels\"])          # H×W uint8, 0…19\n\
         depth_m = np.array(ds[0][\"depth_mm\"]) / 1000.0\n```\n\n\
         ## Citation\n\n```bibtex\n{CITATION}\n```\n"
    );
    t
}
