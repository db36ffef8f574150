//! Object categories: the 8 recognition targets and the non-target furniture that occludes them.
use serde::{Deserialize, Serialize};

/// The 8 target categories of the benchmark, in the paper's (alphabetical) order; the index is
/// the class label used by the models and the shards.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Category {
    Bed,
    Chair,
    Desk,
    Dresser,
    Fridge,
    Sofa,
    Table,
    Washer,
}

impl Category {
    /// All target categories in label order.
    pub const ALL: [Category; 8] = [
        Category::Bed,
        Category::Chair,
        Category::Desk,
        Category::Dresser,
        Category::Fridge,
        Category::Sofa,
        Category::Table,
        Category::Washer,
    ];
    /// Number of target categories.
    pub const COUNT: usize = 8;

    /// The class label (0..8).
    pub fn index(self) -> usize {
        self as usize
    }
    /// The category with label `i`.
    pub fn from_index(i: usize) -> Option<Category> {
        Self::ALL.get(i).copied()
    }
    /// Lower-case name as used in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            Category::Bed => "bed",
            Category::Chair => "chair",
            Category::Desk => "desk",
            Category::Dresser => "dresser",
            Category::Fridge => "fridge",
            Category::Sofa => "sofa",
            Category::Table => "table",
            Category::Washer => "washer",
        }
    }
    /// Parses a lower-case name.
    pub fn from_name(s: &str) -> Option<Category> {
        Self::ALL.iter().copied().find(|c| c.name() == s)
    }

    /// The most frequent of `items`, the lowest label on a tie (the copy baselines' class);
    /// None for none.
    pub fn most_frequent(items: impl IntoIterator<Item = Category>) -> Option<Category> {
        let mut counts = [0usize; Category::COUNT];
        for c in items {
            counts[c.index()] += 1;
        }
        (0..Category::COUNT)
            .filter(|&c| counts[c] > 0)
            .max_by_key(|&c| (counts[c], usize::MAX - c))
            .and_then(Category::from_index)
    }
}

impl std::fmt::Display for Category {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Non-target furniture: present to occlude and to distract, never a recognition target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Clutter {
    Cabinet,
    Shelf,
    Wardrobe,
    Plant,
    Lamp,
    TvStand,
    Box,
    Counter,
    Toilet,
    Nightstand,
    Armchair,
}

impl Clutter {
    /// All clutter kinds.
    pub const ALL: [Clutter; 11] = [
        Clutter::Cabinet,
        Clutter::Shelf,
        Clutter::Wardrobe,
        Clutter::Plant,
        Clutter::Lamp,
        Clutter::TvStand,
        Clutter::Box,
        Clutter::Counter,
        Clutter::Toilet,
        Clutter::Nightstand,
        Clutter::Armchair,
    ];
    /// Snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            Clutter::Cabinet => "cabinet",
            Clutter::Shelf => "shelf",
            Clutter::Wardrobe => "wardrobe",
            Clutter::Plant => "plant",
            Clutter::Lamp => "lamp",
            Clutter::TvStand => "tv_stand",
            Clutter::Box => "box",
            Clutter::Counter => "counter",
            Clutter::Toilet => "toilet",
            Clutter::Nightstand => "nightstand",
            Clutter::Armchair => "armchair",
        }
    }
}

/// What an object in a house is: a target category or clutter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Kind {
    /// A recognition target.
    Target(Category),
    /// Occluding, non-target furniture.
    Clutter(Clutter),
}

impl Kind {
    /// The target category, if this is a target.
    pub fn category(self) -> Option<Category> {
        match self {
            Kind::Target(c) => Some(c),
            Kind::Clutter(_) => None,
        }
    }
    /// The name (category or clutter name).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Target(c) => c.name(),
            Kind::Clutter(c) => c.name(),
        }
    }
}

/// The classes of stage 0's dense labels (the `views` table's `labels` plane): what every pixel
/// of a frame shows. Index 0 is the house itself or nothing (walls, floor, ceiling, doors,
/// windows), then the 8 target categories in label order, then the clutter kinds in
/// [`Clutter::ALL`] order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DenseClass {
    /// Structure, or no surface.
    Structure,
    /// A recognition target's category.
    Target(Category),
    /// A clutter kind.
    Clutter(Clutter),
}

impl DenseClass {
    /// Number of dense classes: structure, the targets, the clutter kinds.
    pub const COUNT: usize = 1 + Category::COUNT + Clutter::ALL.len();

    /// The class of an object of kind `kind` (None: structure).
    pub fn of(kind: Option<Kind>) -> DenseClass {
        match kind {
            None => DenseClass::Structure,
            Some(Kind::Target(c)) => DenseClass::Target(c),
            Some(Kind::Clutter(c)) => DenseClass::Clutter(c),
        }
    }

    /// The label stored per pixel (0..[`DenseClass::COUNT`]).
    pub fn index(self) -> u8 {
        match self {
            DenseClass::Structure => 0,
            DenseClass::Target(c) => 1 + c.index() as u8,
            DenseClass::Clutter(c) => (1 + Category::COUNT + c as usize) as u8,
        }
    }

    /// The class with label `i`.
    pub fn from_index(i: u8) -> Option<DenseClass> {
        let i = i as usize;
        if i == 0 {
            Some(DenseClass::Structure)
        } else if i <= Category::COUNT {
            Category::from_index(i - 1).map(DenseClass::Target)
        } else {
            Clutter::ALL
                .get(i - 1 - Category::COUNT)
                .copied()
                .map(DenseClass::Clutter)
        }
    }

    /// Its name (`structure`, a category or a clutter name).
    pub fn name(self) -> &'static str {
        match self {
            DenseClass::Structure => "structure",
            DenseClass::Target(c) => c.name(),
            DenseClass::Clutter(c) => c.name(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_round_trip() {
        for (i, c) in Category::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Category::from_index(i), Some(*c));
            assert_eq!(Category::from_name(c.name()), Some(*c));
        }
        assert_eq!(Category::from_index(8), None);
        assert_eq!(Category::from_name("lamp"), None);
    }

    #[test]
    fn the_most_frequent_category_takes_the_lowest_label_on_a_tie() {
        use Category::*;
        assert_eq!(Category::most_frequent([Sofa, Bed, Sofa]), Some(Sofa));
        assert_eq!(Category::most_frequent([Washer, Chair]), Some(Chair));
        assert_eq!(Category::most_frequent([]), None);
    }

    #[test]
    fn dense_classes_are_numbered_once_each() {
        let mut seen = std::collections::HashSet::new();
        let all = std::iter::once(None)
            .chain(Category::ALL.iter().map(|&c| Some(Kind::Target(c))))
            .chain(Clutter::ALL.iter().map(|&c| Some(Kind::Clutter(c))));
        for k in all {
            let d = DenseClass::of(k);
            assert!((d.index() as usize) < DenseClass::COUNT);
            assert_eq!(DenseClass::from_index(d.index()), Some(d));
            assert!(seen.insert(d.index()), "{} twice", d.name());
        }
        assert_eq!(seen.len(), DenseClass::COUNT);
        assert_eq!(DenseClass::from_index(DenseClass::COUNT as u8), None);
        assert_eq!(DenseClass::of(Some(Kind::Target(Category::Bed))).index(), 1);
    }

    #[test]
    fn kind_serialises_to_plain_names() {
        let s = serde_json::to_string(&Kind::Target(Category::Sofa)).unwrap();
        assert_eq!(s, "\"sofa\"");
        let k: Kind = serde_json::from_str("\"tv_stand\"").unwrap();
        assert_eq!(k, Kind::Clutter(Clutter::TvStand));
    }
}
