//! The Parquet key-value metadata of a shard file: the `huggingface` value (the `datasets`
//! features, so `load_dataset` decodes frames as images), the same features as a dataset
//! card's YAML, and the `evr` value (schema version, table, generator version). All follow from
//! a table's Arrow schema.
use super::{SCHEMA_VERSION, Table};
use arrow_schema::{DataType, Fields};

/// Parquet key-value metadata key holding the Hugging Face `datasets` features.
pub const HF_METADATA_KEY: &str = "huggingface";
/// Parquet key-value metadata key holding `{"schema_version", "table", "generator_version"}`.
pub const EVR_METADATA_KEY: &str = "evr";

// The `datasets` feature of one column as JSON; an image struct is an `Image` (the episodes'
// `frames`, a list of them, a `Sequence` of `Image`).
fn hf_feature(dt: &DataType) -> String {
    let value = |d: &str| format!(r#"{{"dtype": "{d}", "_type": "Value"}}"#);
    match dt {
        DataType::Struct(fs) if is_image(fs) => r#"{"_type": "Image"}"#.to_string(),
        DataType::Utf8 => value("string"),
        DataType::Binary => value("binary"),
        DataType::Boolean => value("bool"),
        DataType::UInt8 => value("uint8"),
        DataType::UInt32 => value("uint32"),
        DataType::Int32 => value("int32"),
        DataType::Float32 => value("float32"),
        DataType::Struct(fs) => struct_features(fs),
        // A list of structs is written as a one-element JSON list (list<struct>, not the
        // struct-of-lists that `Sequence(dict)` would mean).
        DataType::List(item) if matches!(item.data_type(), DataType::Struct(fs) if !is_image(fs)) =>
        {
            format!("[{}]", hf_feature(item.data_type()))
        }
        DataType::List(item) => format!(
            r#"{{"feature": {}, "_type": "Sequence"}}"#,
            hf_feature(item.data_type())
        ),
        DataType::FixedSizeList(item, n) => format!(
            r#"{{"feature": {}, "length": {n}, "_type": "Sequence"}}"#,
            hf_feature(item.data_type())
        ),
        other => value(&other.to_string().to_lowercase()),
    }
}

// Whether a struct is one encoded image in the `Image` layout `struct<bytes, path>` (the
// views' image, labels and depth; the episodes' `frames` hold a list of them).
fn is_image(fs: &Fields) -> bool {
    fs.len() == 2
        && fs[0].name() == "bytes"
        && *fs[0].data_type() == DataType::Binary
        && fs[1].name() == "path"
        && *fs[1].data_type() == DataType::Utf8
}

// The features of a struct's fields (or a table's columns) as a JSON object, in field order.
fn struct_features(fs: &Fields) -> String {
    let parts: Vec<String> = fs
        .iter()
        .map(|f| {
            format!(
                "{}: {}",
                serde_json::Value::String(f.name().clone()),
                hf_feature(f.data_type())
            )
        })
        .collect();
    format!("{{{}}}", parts.join(", "))
}

/// The `huggingface` metadata value for a table: `{"info": {"features": {...}}}`, columns in
/// schema order, `frames` declared as a `Sequence` of `Image`.
pub fn hf_metadata<T: Table>() -> String {
    format!(
        r#"{{"info": {{"features": {}}}}}"#,
        struct_features(T::schema().fields())
    )
}

/// The table's features in the YAML form of a dataset card's `dataset_info.features` (what
/// `datasets.Features._to_yaml_list` writes for [`hf_metadata`]'s features), as lines indented
/// by `indent` spaces.
pub fn hf_yaml_features<T: Table>(indent: usize) -> String {
    let pad = " ".repeat(indent);
    T::schema()
        .fields()
        .iter()
        .flat_map(|f| yaml_field(f.name(), f.data_type()))
        .map(|l| format!("{pad}{l}\n"))
        .collect()
}

// The YAML `dtype` of a scalar type; `None` for the nested types.
fn yaml_dtype(dt: &DataType) -> Option<String> {
    Some(
        match dt {
            DataType::Utf8 => "string",
            DataType::Binary => "binary",
            DataType::Boolean => "bool",
            DataType::UInt8 => "uint8",
            DataType::UInt32 => "uint32",
            DataType::Int32 => "int32",
            DataType::Float32 => "float32",
            DataType::Struct(fs) if is_image(fs) => "image",
            DataType::Struct(_) | DataType::List(_) | DataType::FixedSizeList(..) => return None,
            other => return Some(other.to_string().to_lowercase()),
        }
        .to_string(),
    )
}

// One feature's YAML entry: `- name: …` and its body, indented.
fn yaml_field(name: &str, dt: &DataType) -> Vec<String> {
    let mut v = vec![format!("- name: {name}")];
    v.extend(yaml_body(dt).into_iter().map(|l| format!("  {l}")));
    v
}

// The mapping of one feature, simplified as `datasets` does: `list: <dtype>` for a list of
// values, the struct's fields directly under `list:` for a list of structs.
fn yaml_body(dt: &DataType) -> Vec<String> {
    if let Some(d) = yaml_dtype(dt) {
        return vec![format!("dtype: {d}")];
    }
    let fields = |fs: &Fields| -> Vec<String> {
        fs.iter()
            .flat_map(|f| yaml_field(f.name(), f.data_type()))
            .collect()
    };
    let list = |item: &DataType| -> Vec<String> {
        match (yaml_dtype(item), item) {
            (Some(d), _) => vec![format!("list: {d}")],
            (None, DataType::Struct(fs)) => std::iter::once("list:".to_string())
                .chain(fields(fs))
                .collect(),
            (None, other) => std::iter::once("list:".to_string())
                .chain(yaml_body(other).into_iter().map(|l| format!("  {l}")))
                .collect(),
        }
    };
    match dt {
        DataType::Struct(fs) => std::iter::once("struct:".to_string())
            .chain(fields(fs))
            .collect(),
        DataType::List(item) => list(item.data_type()),
        DataType::FixedSizeList(item, n) => {
            let mut v = list(item.data_type());
            v.push(format!("length: {n}"));
            v
        }
        _ => unreachable!("yaml_dtype covers every other type"),
    }
}

/// The `evr` metadata value for a table.
pub fn evr_metadata<T: Table>() -> String {
    serde_json::json!({
        "schema_version": SCHEMA_VERSION,
        "table": T::NAME,
        "generator_version": crate::GENERATOR_VERSION,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::super::{EpisodeRecord, InstanceRecord};
    use super::*;

    #[test]
    fn metadata_is_json_and_declares_images() {
        let v: serde_json::Value = serde_json::from_str(&hf_metadata::<EpisodeRecord>()).unwrap();
        let feats = &v["info"]["features"];
        assert_eq!(feats["frames"]["feature"]["_type"], "Image");
        assert_eq!(feats["frames"]["_type"], "Sequence");
        assert_eq!(feats["visible_box"]["feature"]["length"], 4);
        assert!(feats["poses"].is_array());
        assert_eq!(
            feats.as_object().unwrap().len(),
            EpisodeRecord::schema().fields().len()
        );
        let v: serde_json::Value = serde_json::from_str(&hf_metadata::<InstanceRecord>()).unwrap();
        assert_eq!(v["info"]["features"]["label"]["dtype"], "uint8");
        let e: serde_json::Value = serde_json::from_str(&evr_metadata::<InstanceRecord>()).unwrap();
        assert_eq!(e["schema_version"], SCHEMA_VERSION);
    }

    #[test]
    fn card_features_are_the_yaml_datasets_writes() {
        // As `datasets.Features._to_yaml_list` prints them (checked against datasets 5.2).
        let y = hf_yaml_features::<EpisodeRecord>(0);
        for part in [
            "- name: frames\n  list: image\n",
            "- name: poses\n  list:\n  - name: x\n    dtype: float32\n",
            "- name: visible_box\n  list:\n    list: float32\n    length: 4\n",
            "- name: actions\n  list: uint8\n",
            "- name: visible_mask\n  list:\n  - name: size\n    list: int32\n  - name: counts\n    dtype: string\n",
        ] {
            assert!(y.contains(part), "missing {part:?} in\n{y}");
        }
        let y = hf_yaml_features::<InstanceRecord>(2);
        assert!(y.contains("  - name: spawn_pose\n    struct:\n    - name: x\n"));
        assert!(y.contains("  - name: amodal_box\n    list: float32\n    length: 4\n"));
        assert_eq!(
            y.matches("- name: ").count(),
            InstanceRecord::schema().fields().len() + 3
        );
    }
}
