//! One line of meaning per column of the dataset tables, for the dataset card (and any other
//! reader-facing listing); a test keeps it in step with the Arrow schemas.
use super::{EpisodeRecord, InstanceRecord, Table, ViewRecord};

/// `(column, meaning)` of the `instances` table, in schema order.
pub const INSTANCE_COLUMNS: &[(&str, &str)] = &[
    (
        "instance_id",
        "`split/house/category/NN`, e.g. `train/house-0003/bed/02`",
    ),
    ("split", "`train` / `val` / `test`"),
    (
        "house_id",
        "`house-NNNN`, the house index fed to the generator",
    ),
    (
        "object_id",
        "the target's instance id in the house: its index in the house spec's objects + 1",
    ),
    (
        "category",
        "bed, chair, desk, dresser, fridge, sofa, table or washer",
    ),
    ("label", "class label 0…7 in that (alphabetical) order"),
    (
        "difficulty",
        "`hard` when the spawn visibility is below 0.5, else `easy`",
    ),
    (
        "visibility",
        "visible pixels / amodal pixels at the spawn pose (frame 0)",
    ),
    (
        "spawn_pose",
        "agent pose `(x, z, yaw_deg)` at spawn (metres, degrees)",
    ),
    (
        "distance_m",
        "floor distance from the spawn to the target centre",
    ),
    (
        "visible_box",
        "b_0: box `[x0, y0, x1, y1]` of the visible target in frame 0 (image pixels, exclusive ends)",
    ),
    (
        "amodal_box",
        "amodal box in frame 0, image coordinates (may extend past the image)",
    ),
    ("visible_area", "visible pixels of the target in frame 0"),
    (
        "amodal_area",
        "amodal pixels of the target in frame 0 (on the canvas)",
    ),
    (
        "shortest_actions",
        "the whole shortest path to a pose that sees the target (unpadded)",
    ),
    ("shortest_len", "its length"),
    (
        "random_paths",
        "random-path episodes stored for this instance",
    ),
];

/// `(column, meaning)` of the `episodes` table, in schema order.
pub const EPISODE_COLUMNS: &[(&str, &str)] = &[
    ("episode_id", "`<instance_id>/<path_kind>-<k>`"),
    ("instance_id", "the instance (row of `instances`)"),
    ("split", "`train` / `val` / `test`"),
    ("house_id", "the house"),
    (
        "path_kind",
        "`shortest` / `random` / `active` (a trained policy's path)",
    ),
    ("path_index", "k among the paths of that kind"),
    (
        "frames",
        "T + 1 RGB frames I_0 … I_T (JPEG or PNG bytes; images in `datasets`)",
    ),
    ("poses", "agent pose at each frame (T + 1)"),
    (
        "actions",
        "action t leads from frame t−1 to t (T): 0 forward, 1 backward, 2 left, 3 right, 4 turn-left, 5 turn-right",
    ),
    (
        "collided",
        "whether action t hit an obstacle (the agent stayed) (T)",
    ),
    (
        "distance_m",
        "floor distance to the target centre at each frame (T + 1)",
    ),
    (
        "visible_mask",
        "the target's visible mask per frame, COCO RLE on the image (T + 1)",
    ),
    (
        "amodal_mask",
        "the target's amodal mask per frame, COCO RLE on the canvas (image + border) (T + 1)",
    ),
    (
        "visible_box",
        "visible box per frame, `[0, 0, 0, 0]` when invisible (T + 1)",
    ),
    (
        "amodal_box",
        "amodal box per frame, image coordinates (T + 1)",
    ),
    ("visibility", "visibility per frame (T + 1)"),
];

/// `(column, meaning)` of the `views` table (stage 0's data), in schema order.
pub const VIEW_COLUMNS: &[(&str, &str)] = &[
    (
        "view_id",
        "`house-NNNN/vNNNN`: the house and the view's number in it",
    ),
    (
        "split",
        "always `train`: views are only ever drawn in the benchmark's training houses",
    ),
    ("house_id", "`house-NNNN`"),
    (
        "pose",
        "camera pose `{x, z, yaw_deg}` (metres, degrees), looking at one object of the house",
    ),
    (
        "image",
        "the RGB frame (`{bytes, path}`, the profile's format), camera width × height",
    ),
    (
        "labels",
        "8-bit grey PNG: each pixel's class — 0 structure or nothing, 1–8 the target \
         categories in label order, 9–19 the clutter kinds (`DenseClass`)",
    ),
    (
        "depth_mm",
        "16-bit grey PNG: millimetres along the view axis, 0 where nothing was hit",
    ),
];

/// The column list of table `T` (its Arrow field names, in order) paired with the meanings.
pub fn documented<T: Table>(
    docs: &'static [(&'static str, &'static str)],
) -> Vec<(String, &'static str)> {
    T::schema()
        .fields()
        .iter()
        .map(|f| {
            let meaning = docs
                .iter()
                .find(|(n, _)| *n == f.name())
                .map_or("", |(_, m)| *m);
            (f.name().clone(), meaning)
        })
        .collect()
}

/// The documented columns of the instances table.
pub fn instance_columns() -> Vec<(String, &'static str)> {
    documented::<InstanceRecord>(INSTANCE_COLUMNS)
}

/// The documented columns of the views table.
pub fn view_columns() -> Vec<(String, &'static str)> {
    documented::<ViewRecord>(VIEW_COLUMNS)
}

/// The documented columns of the episodes table.
pub fn episode_columns() -> Vec<(String, &'static str)> {
    documented::<EpisodeRecord>(EPISODE_COLUMNS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names<T: Table>() -> Vec<String> {
        T::schema()
            .fields()
            .iter()
            .map(|f| f.name().clone())
            .collect()
    }

    #[test]
    fn every_column_has_one_meaning_in_schema_order() {
        let doc = |d: &[(&str, &str)]| d.iter().map(|(n, _)| n.to_string()).collect::<Vec<_>>();
        assert_eq!(doc(INSTANCE_COLUMNS), names::<InstanceRecord>());
        assert_eq!(doc(EPISODE_COLUMNS), names::<EpisodeRecord>());
        assert_eq!(doc(VIEW_COLUMNS), names::<ViewRecord>());
        assert!(episode_columns().iter().all(|(_, m)| !m.is_empty()));
    }
}
