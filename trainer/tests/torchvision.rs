//! Our ResNet trunk is torchvision's, layer for layer: small ResNet-18 / ResNet-50 nets built from
//! torchvision's own code (`scripts/make_torchvision_fixture.py`, files in
//! `tests/fixtures/torchvision/`) are converted by `scripts/torchvision_to_safetensors.py`,
//! loaded through `backbone::load_torchvision` into the trunk and res5 head the model builds, and
//! must reproduce torchvision's C4 (layer3 output) and res5 (layer4 on C4) with FrozenBN and with
//! BatchNorm in eval mode. Strides, padding, BN eps, downsample placement and ReLU placement all
//! change the outputs far beyond the tolerance (the fixture script checks that for eps and a
//! missing ReLU).
use evr_trainer::model::CLASSES;
use evr_trainer::model::backbone::{ResNetC4, load_torchvision};
use evr_trainer::model::config::{ModelConfig, NormKind};
use evr_trainer::model::heads::Res5Head;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use tch::{Device, Kind, Tensor, nn};

/// Max abs error allowed on C4 and res5 in float32 (values are O(1)–O(10); torch's own float32
/// forward is up to 2e-5 off the references, see the fixture's README).
const TOLERANCE: f64 = 1e-4;
/// The same in float64: only the references' float32 storage (≤ ~1e-6) is left.
const TOLERANCE_F64: f64 = 1e-5;

/// (fixture net, depth, backbone.width): stem 4 and 2 channels (see the fixture's README).
const NETS: [(&str, u32, f64); 2] = [("resnet18", 18, 1.0 / 16.0), ("resnet50", 50, 1.0 / 32.0)];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixture(name: &str) -> PathBuf {
    repo().join("tests/fixtures/torchvision").join(name)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("evr-tv-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the converter with the project's Python (`EVR_PYTHON`, set by `scripts/test-env.sh`).
fn convert(input: &Path, output: &Path) -> Output {
    let python = std::env::var_os("EVR_PYTHON").expect(
        "EVR_PYTHON is unset: it must name the project venv's python (numpy + safetensors); \
         `source scripts/test-env.sh` sets it",
    );
    Command::new(python)
        .arg(repo().join("scripts/torchvision_to_safetensors.py"))
        .arg(input)
        .arg(output)
        .output()
        .expect("run scripts/torchvision_to_safetensors.py")
}

fn read(path: &Path) -> HashMap<String, Tensor> {
    Tensor::read_safetensors(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_iter()
        .collect()
}

fn cfg(depth: u32, width: f64, norm: NormKind) -> ModelConfig {
    let mut c = ModelConfig::load(repo().join("manifests/models/fixture.json")).unwrap();
    c.backbone.depth = depth;
    c.backbone.width = width;
    c.backbone.norm = norm;
    // res5 reads C4 directly here (in the model it reads the GRU's fused map, `gru.hidden`).
    c.gru.hidden = c.c4_channels();
    c.validate().unwrap();
    c
}

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    assert_eq!(a.size(), b.size());
    (a.to_kind(Kind::Double) - b.to_kind(Kind::Double))
        .abs()
        .max()
        .double_value(&[])
}

#[test]
fn trunk_and_res5_equal_torchvision() {
    tch::set_num_threads(1);
    let dir = tmp("equal");
    let mut rows = Vec::new();
    for (net, depth, width) in NETS {
        let original = fixture(&format!("{net}.torchvision.safetensors"));
        let converted = dir.join(format!("{net}.safetensors"));
        let o = convert(&original, &converted);
        assert!(
            o.status.success(),
            "converter on {}: {}",
            original.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        let summary = String::from_utf8_lossy(&o.stdout);
        let arch = if depth == 18 { "resnet18" } else { "resnet50" };
        assert!(summary.contains(arch), "{summary}");
        let file = read(&converted);
        assert!(
            !file
                .keys()
                .any(|k| k.starts_with("fc.") || k.ends_with("num_batches_tracked")),
            "the converter kept fc / num_batches_tracked"
        );
        let io = read(&fixture(&format!("{net}.io.safetensors")));
        let (input, c4_ref, res5_ref) = (&io["input"], &io["c4"], &io["res5"]);

        for norm in [NormKind::FrozenBn, NormKind::BatchNorm] {
            let c = cfg(depth, width, norm);
            let mut vs = nn::VarStore::new(Device::Cpu);
            let root = vs.root();
            // What `TemporalMaskRcnn::new` builds, at the same paths.
            let trunk = ResNetC4::new(&(&root / "backbone"), &c);
            let head = Res5Head::new(&(&root / "head"), &c, c.gru.hidden, CLASSES);
            let report = load_torchvision(&vs, &converted).unwrap();
            assert!(report.res5);
            assert!(report.ignored.is_empty(), "{:?}", report.ignored);
            assert_eq!(report.loaded, file.len());
            let trunk_vars = vs
                .variables()
                .keys()
                .filter(|k| k.starts_with("backbone.") || k.starts_with("head.layer4."))
                .count();
            assert_eq!(
                report.loaded, trunk_vars,
                "{net}: not every trunk tensor loaded"
            );

            // The raw torchvision file (fc, num_batches_tracked and all) loads to the same bits.
            let vs_raw = nn::VarStore::new(Device::Cpu);
            let _t = ResNetC4::new(&(vs_raw.root() / "backbone"), &c);
            let _h = Res5Head::new(&(vs_raw.root() / "head"), &c, c.gru.hidden, CLASSES);
            let raw = load_torchvision(&vs_raw, &original).unwrap();
            assert_eq!(raw.loaded, report.loaded);
            assert!(raw.ignored.iter().any(|n| n.starts_with("fc.")));
            let a = vs.variables();
            for (k, v) in vs_raw.variables() {
                if k.starts_with("backbone.") || k.starts_with("head.layer4.") {
                    assert!(
                        v.equal(&a[&k]),
                        "{k} differs between raw and converted file"
                    );
                }
            }

            let _g = tch::no_grad_guard();
            // float32, as the trainer runs; then the same model in float64, which takes the
            // rounding out of the comparison (the references are float64 results stored as
            // float32, so ~1e-6 is the floor) and makes any structural difference stand out.
            let mut errs = Vec::new();
            for kind in [Kind::Float, Kind::Double] {
                if kind == Kind::Double {
                    vs.double();
                }
                let c4 = trunk.forward(&input.to_kind(kind), false);
                assert_eq!(c4.kind(), kind);
                let e_c4 = max_abs(&c4, c4_ref);
                let res5 = head.res5(&c4_ref.to_kind(kind), false);
                let e_res5 = max_abs(&res5, res5_ref);
                let row = format!(
                    "{net} {norm:?} {kind:?}: C4 {:?} max abs err {e_c4:.2e}, res5 {:?} max abs \
                     err {e_res5:.2e} (|C4| ≤ {:.2}, |res5| ≤ {:.2})",
                    c4.size(),
                    res5.size(),
                    c4_ref.abs().max().double_value(&[]),
                    res5_ref.abs().max().double_value(&[]),
                );
                println!("{row}");
                rows.push(row);
                errs.push((kind, e_c4, e_res5));
            }
            for (kind, e_c4, e_res5) in errs {
                let tol = if kind == Kind::Float {
                    TOLERANCE
                } else {
                    TOLERANCE_F64
                };
                assert!(
                    e_c4 <= tol && e_res5 <= tol,
                    "{net} {norm:?} {kind:?}: C4 err {e_c4:.3e}, res5 err {e_res5:.3e} > \
                     {tol:e}: our trunk is not torchvision's"
                );
            }
        }
    }
    println!("summary:");
    for r in &rows {
        println!("  {r}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn converter_rejects_unknown_names_in_one_line() {
    let dir = tmp("reject");
    let mut named: Vec<(String, Tensor)> =
        Tensor::read_safetensors(fixture("resnet18.torchvision.safetensors")).unwrap();
    // A name no torchvision ResNet has (our own VarStore prefix, not DataParallel's `module.`).
    for (n, _) in named.iter_mut() {
        if n == "layer2.0.conv1.weight" {
            *n = "backbone.layer2.0.conv1.weight".into();
        }
    }
    let bad = dir.join("bad.safetensors");
    let refs: Vec<(&str, &Tensor)> = named.iter().map(|(n, t)| (n.as_str(), t)).collect();
    Tensor::write_safetensors(&refs, &bad).unwrap();
    let out = dir.join("out.safetensors");
    let o = convert(&bad, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("bad.safetensors"), "{err}");
    assert!(err.contains("backbone.layer2.0.conv1.weight"), "{err}");
    assert!(!out.exists() && !dir.join("out.safetensors.tmp").exists());
    std::fs::remove_dir_all(&dir).ok();
}
