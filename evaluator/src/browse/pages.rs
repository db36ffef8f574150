//! The site's HTML: the index (a table the script fills from `data/index.js`), one page per
//! instance (its paths as frame strips with overlays, the map, and with a run each row's
//! predictions step by step) and the run page. Pages are plain strings: nothing here needs a
//! template engine, and every piece of data that reaches the HTML goes through [`esc`].
use super::episodes::{EpisodeView, FrameView};
use super::images::{self, css};
use super::preds::{RowPreds, StepView, row_slug};
use evr_core::actions::Action;
use evr_core::bbox::PixelBox;
use evr_core::canvas::Canvas;
use evr_core::categories::Category;
use evr_core::shards::{InstanceRecord, PathKind};
use evr_generator::viz::category_color;
use std::fmt::Write;

/// Appends formatted text to a String (which cannot fail).
macro_rules! w {
    ($s:expr, $($t:tt)*) => {{
        let _ = write!($s, $($t)*);
    }};
}

/// HTML-escapes text for element content and attribute values.
pub(super) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// The head of every page; `up` is the way back to the site root (`""` or `"../"`).
fn head(title: &str, up: &str, page: &str) -> String {
    format!(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<link rel=\"icon\" href=\"data:,\">\n\
         <link rel=\"stylesheet\" href=\"{up}style.css\">\n</head>\n<body data-page=\"{page}\">\n",
        esc(title)
    )
}

fn tail(up: &str) -> String {
    format!("<script src=\"{up}app.js\"></script>\n</body>\n</html>\n")
}

/// A number with `d` decimals, or an en dash for a missing (NaN) one.
fn num(v: f32, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "–".into()
    }
}

/// Positions on the canvas (image + border) as CSS percentages, so a frame scales with its box.
struct Geometry {
    w: f32,
    h: f32,
    b: f32,
}

impl Geometry {
    fn of(c: &Canvas) -> Geometry {
        Geometry {
            w: c.width as f32,
            h: c.height as f32,
            b: c.border as f32,
        }
    }
    fn cw(&self) -> f32 {
        self.w + 2.0 * self.b
    }
    fn ch(&self) -> f32 {
        self.h + 2.0 * self.b
    }
    /// `left/top/width/height` of a canvas rectangle, clipped to the canvas.
    fn rect(&self, x0: f32, y0: f32, x1: f32, y1: f32) -> String {
        let (cw, ch) = (self.cw(), self.ch());
        let (x0, x1) = (x0.clamp(0.0, cw), x1.clamp(0.0, cw));
        let (y0, y1) = (y0.clamp(0.0, ch), y1.clamp(0.0, ch));
        format!(
            "left:{:.3}%;top:{:.3}%;width:{:.3}%;height:{:.3}%",
            100.0 * x0 / cw,
            100.0 * y0 / ch,
            100.0 * (x1 - x0).max(0.0) / cw,
            100.0 * (y1 - y0).max(0.0) / ch
        )
    }
    /// Where the image lies inside the canvas.
    fn image(&self) -> String {
        self.rect(self.b, self.b, self.b + self.w, self.b + self.h)
    }
    /// Where an image-coordinate box lies on the canvas; None for the empty or a non-finite box.
    fn boxed(&self, b: &PixelBox) -> Option<String> {
        (b.is_ordered() && !b.is_empty())
            .then(|| self.rect(b.x0 + self.b, b.y0 + self.b, b.x1 + self.b, b.y1 + self.b))
    }
    fn aspect(&self) -> String {
        format!("aspect-ratio:{}/{}", self.cw(), self.ch())
    }
}

/// One layer of a frame.
enum Layer<'a> {
    /// An image-sized overlay PNG.
    OnImage(&'a str, &'static str),
    /// A canvas-sized overlay PNG.
    OnCanvas(&'a str, &'static str),
    /// A box outline (image coordinates).
    Box(&'a PixelBox, &'static str),
}

/// A frame figure: the canvas area, the image inset by the border, the overlays on top.
fn frame(
    g: &Geometry,
    up: &str,
    image: &str,
    alt: &str,
    layers: &[Layer],
    caption: &str,
) -> String {
    let mut s = format!(
        "<figure class=\"frame\"><div class=\"cv\" style=\"{}\">\
         <img class=\"im\" src=\"{up}{}\" alt=\"{}\" style=\"{}\">",
        g.aspect(),
        esc(image),
        esc(alt),
        g.image()
    );
    for l in layers {
        match l {
            Layer::OnImage(src, class) => w!(
                s,
                "<img class=\"ov {class}\" src=\"{up}{}\" alt=\"\" style=\"{}\">",
                esc(src),
                g.image()
            ),
            Layer::OnCanvas(src, class) => w!(
                s,
                "<img class=\"ov {class}\" src=\"{up}{}\" alt=\"\" style=\"left:0;top:0;width:100%;height:100%\">",
                esc(src)
            ),
            Layer::Box(b, class) => {
                if let Some(style) = g.boxed(b) {
                    w!(s, "<div class=\"ov {class}\" style=\"{style}\"></div>");
                }
            }
        }
    }
    w!(s, "</div><figcaption>{caption}</figcaption></figure>");
    s
}

/// The overlay layers of a ground-truth frame.
fn truth_layers(f: &FrameView) -> Vec<Layer<'_>> {
    let mut v = Vec::new();
    if let Some(m) = &f.amodal_mask {
        v.push(Layer::OnCanvas(m, "amask"));
    }
    if let Some(m) = &f.visible_mask {
        v.push(Layer::OnImage(m, "vmask"));
    }
    v.push(Layer::Box(&f.amodal_box, "abox"));
    v.push(Layer::Box(&f.visible_box, "vbox"));
    v
}

fn action_name(a: u8) -> String {
    Action::from_index(a).map_or_else(|| format!("action {a}"), |a| a.name().to_string())
}

/// The legend entries of the overlays (checkbox name, label, CSS class of the swatch).
const OVERLAYS: [(&str, &str); 6] = [
    ("vmask", "visible mask"),
    ("amask", "amodal mask"),
    ("vbox", "visible box b₀"),
    ("abox", "amodal box"),
    ("pmask", "predicted mask"),
    ("pbox", "predicted box"),
];

/// Everything an instance page shows.
pub(super) struct InstancePage<'a> {
    /// The instance's row.
    pub rec: &'a InstanceRecord,
    /// Its paths.
    pub episodes: &'a [EpisodeView],
    /// The map PNG, if drawn.
    pub map: Option<&'a str>,
    /// The run's rows (None without `--run`).
    pub preds: Option<&'a [&'a RowPreds]>,
    /// The previous and next instance pages (file name inside `inst/`, id).
    pub prev: Option<(&'a str, &'a str)>,
    /// See `prev`.
    pub next: Option<(&'a str, &'a str)>,
    /// Whether the site has a run page.
    pub run_page: bool,
}

/// An instance page (it lives in `inst/`, so every link goes up one folder).
pub(super) fn instance_page(p: &InstancePage, canvas: &Canvas, steps: usize) -> String {
    let up = "../";
    let g = Geometry::of(canvas);
    let r = p.rec;
    let mut s = head(&format!("{} · EVR", r.instance_id), up, "instance");
    w!(
        s,
        "<header><nav><a id=\"to-index\" href=\"../index.html\">← all instances</a>"
    );
    if let Some((f, id)) = p.prev {
        w!(
            s,
            " · <a id=\"prev\" href=\"{}\" title=\"{}\">← previous</a>",
            esc(f),
            esc(id)
        );
    }
    if let Some((f, id)) = p.next {
        w!(
            s,
            " · <a id=\"next\" href=\"{}\" title=\"{}\">next →</a>",
            esc(f),
            esc(id)
        );
    }
    if p.run_page {
        w!(s, " · <a href=\"../run.html\">run: tables and figures</a>");
    }
    w!(
        s,
        "</nav>\n<h1>{}</h1></header>\n<main>\n",
        esc(&r.instance_id)
    );

    // Facts and the map side by side.
    let cat = css(category_color(r.category));
    w!(s, "<div class=\"top\">\n<dl class=\"facts\">");
    let facts: [(&str, String); 11] = [
        ("split", esc(r.split.name())),
        ("house", esc(&r.house_id)),
        ("object id", r.object_id.to_string()),
        (
            "category",
            format!(
                "<span class=\"sw\" style=\"background:{cat}\"></span>{}",
                esc(r.category.name())
            ),
        ),
        (
            "difficulty",
            format!("<span class=\"{0}\">{0}</span>", r.difficulty.name()),
        ),
        ("visibility", num(r.visibility, 3)),
        ("distance", format!("{} m", num(r.distance_m, 2))),
        (
            "visible / amodal px",
            format!("{} / {}", r.visible_area, r.amodal_area),
        ),
        (
            "spawn pose",
            format!(
                "x {} z {} yaw {}°",
                num(r.spawn.x, 2),
                num(r.spawn.z, 2),
                num(r.spawn.yaw_deg, 0)
            ),
        ),
        ("shortest path", format!("{} actions", r.shortest_len)),
        ("random paths", r.random_paths.to_string()),
    ];
    for (k, v) in facts {
        w!(s, "<dt>{k}</dt><dd>{v}</dd>");
    }
    w!(s, "</dl>\n");
    if let Some(map) = p.map {
        w!(
            s,
            "<figure class=\"map\"><img id=\"map\" src=\"{up}{}\" alt=\"top-down map of {}\">\
             <figcaption>",
            esc(map),
            esc(&r.house_id)
        );
        for e in p.episodes {
            w!(
                s,
                "<span class=\"sw\" style=\"background:{}\"></span>{} ",
                css(images::path_colour(e.kind, e.index)),
                esc(&e.name())
            );
        }
        w!(
            s,
            "· <span class=\"sw\" style=\"background:#00a000\"></span>start \
             <span class=\"sw\" style=\"background:#c80000\"></span>end \
             · target framed</figcaption></figure>\n"
        );
    }
    w!(s, "</div>\n");

    // Overlay toggles and frame size.
    w!(
        s,
        "<div class=\"toolbar\" id=\"overlays\"><span>overlays:</span>"
    );
    for (k, label) in OVERLAYS {
        if k.starts_with('p') && p.preds.is_none() {
            continue;
        }
        w!(
            s,
            "<label><input type=\"checkbox\" data-overlay=\"{k}\" checked>\
             <span class=\"key {k}\"></span>{label}</label>"
        );
    }
    w!(
        s,
        "<label>size <select id=\"size\"><option value=\"s\">small</option>\
         <option value=\"m\" selected>medium</option><option value=\"l\">large</option></select></label></div>\n"
    );

    // The paths.
    w!(s, "<section id=\"paths\"><h2>Paths</h2>\n");
    if p.episodes.is_empty() {
        w!(
            s,
            "<p class=\"note\">No episodes of this instance were found.</p>\n"
        );
    }
    for e in p.episodes {
        path_section(&mut s, e, r, &g, up, steps);
    }
    w!(s, "</section>\n");

    if let Some(rows) = p.preds {
        predictions_section(&mut s, rows, p.episodes, r, &g, up);
    }
    w!(s, "</main>\n");
    s.push_str(&tail(up));
    s
}

fn path_section(
    s: &mut String,
    e: &EpisodeView,
    r: &InstanceRecord,
    g: &Geometry,
    up: &str,
    steps: usize,
) {
    let name = e.name();
    let what = match e.kind {
        PathKind::Shortest if (r.shortest_len as usize) < steps => format!(
            "shortest path ({} actions, then padded with turn-left/turn-right)",
            r.shortest_len
        ),
        PathKind::Shortest => format!("shortest path ({} actions)", r.shortest_len),
        PathKind::Random => "uniformly random actions".into(),
        PathKind::Active => "the policy's path (rollout)".into(),
    };
    w!(
        s,
        "<section class=\"path\" id=\"p-{0}\" data-kind=\"{1}\"><h3><span class=\"sw\" style=\"background:{2}\"></span>{0} <small>{3}</small></h3>\n",
        esc(&name),
        e.kind.name(),
        css(images::path_colour(e.kind, e.index)),
        esc(&what)
    );
    let names: Vec<String> = e
        .actions
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            let blocked = e.collided.get(i).copied().unwrap_or(false);
            format!(
                "<li{}>{}</li>",
                if blocked {
                    " class=\"blocked\" title=\"collided: the agent stayed\""
                } else {
                    ""
                },
                esc(&action_name(a))
            )
        })
        .collect();
    w!(
        s,
        "<ol class=\"actions\">{}</ol>\n<div class=\"strip\">",
        names.concat()
    );
    for (t, f) in e.frames.iter().enumerate() {
        let act = if t == 0 {
            "start".to_string()
        } else {
            let a = e
                .actions
                .get(t - 1)
                .map_or_else(|| "?".into(), |&a| action_name(a));
            let blocked = e.collided.get(t - 1).copied().unwrap_or(false);
            format!("{}{}", esc(&a), if blocked { " ✕" } else { "" })
        };
        let caption = format!(
            "<b>t={t}</b> {act}<br>vis {} · {} m",
            num(f.visibility, 2),
            num(f.distance_m, 2)
        );
        s.push_str(&frame(
            g,
            up,
            &f.image,
            &format!("{name} frame {t}"),
            &truth_layers(f),
            &caption,
        ));
    }
    w!(s, "</div></section>\n");
}

/// Tiny bars of the class probabilities, in label order and category colours.
fn prob_bars(probs: &[f32]) -> String {
    let title: Vec<String> = probs
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let n = Category::from_index(i).map_or("?", |c| c.name());
            format!("{n} {}", num(*p, 2))
        })
        .collect();
    let mut s = format!(
        "<span class=\"probs\" title=\"{}\">",
        esc(&title.join(", "))
    );
    for (i, p) in probs.iter().enumerate() {
        let c = Category::from_index(i).map_or([128; 3], category_color);
        let h = if p.is_finite() {
            (p * 100.0).clamp(0.0, 100.0)
        } else {
            0.0
        };
        w!(s, "<i style=\"height:{h:.0}%;background:{}\"></i>", css(c));
    }
    s.push_str("</span>");
    s
}

fn predictions_section(
    s: &mut String,
    rows: &[&RowPreds],
    episodes: &[EpisodeView],
    r: &InstanceRecord,
    g: &Geometry,
    up: &str,
) {
    w!(s, "<section id=\"predictions\"><h2>Predictions</h2>\n");
    // Frame 0 is the same view in every episode of the instance (the spawn view).
    let Some(f0) = episodes.first().and_then(|e| e.frames.first()) else {
        w!(
            s,
            "<p class=\"note\">No frames to draw the predictions on.</p></section>\n"
        );
        return;
    };
    if rows.is_empty() {
        w!(
            s,
            "<p class=\"note\">The run has no predictions for this instance (its rows predict another split).</p></section>\n"
        );
        return;
    }
    w!(
        s,
        "<p class=\"note\">Each row's model, after each step t of the path it saw, predicts the \
         class, amodal box and amodal mask of frame 0's target; drawn on frame 0 with the true \
         amodal box. Scores against frame 0's truth, as in Table 1.</p>\n\
         <p class=\"legend\">classes: "
    );
    for c in Category::ALL {
        w!(
            s,
            "<span class=\"sw\" style=\"background:{}\"></span>{} ",
            css(category_color(c)),
            c.name()
        );
    }
    w!(s, "</p>\n<nav class=\"rows\">rows:");
    for rp in rows {
        w!(
            s,
            " <a href=\"#row-{}\">{}</a>",
            row_slug(rp.row),
            esc(rp.row.name())
        );
    }
    w!(s, "</nav>\n");
    let mut truth = truth_layers(f0);
    truth.retain(|l| !matches!(l, Layer::Box(_, "vbox") | Layer::OnImage(_, "vmask")));
    for rp in rows {
        let row = rp.row;
        w!(
            s,
            "<section class=\"pred-row\" id=\"row-{}\" data-row=\"{}\"><h3>{} <small>trained on {}, tested on {}</small></h3>\n",
            row_slug(row),
            esc(row.name()),
            esc(row.name()),
            row.train(),
            row.test()
        );
        for path in &rp.paths {
            w!(
                s,
                "<h4>{}-{}{}</h4>\n<div class=\"strip\">",
                path.kind.name(),
                path.index,
                if path.replicated {
                    " <small>(frame 0 repeated along the path)</small>"
                } else {
                    ""
                }
            );
            let cap = format!("<b>truth</b> {}", esc(r.category.name()));
            s.push_str(&frame(g, up, &f0.image, "frame 0, truth", &truth, &cap));
            for st in &path.steps {
                let mut layers = Vec::new();
                if let Some(m) = &st.mask {
                    layers.push(Layer::OnCanvas(m, "pmask"));
                }
                layers.push(Layer::Box(&f0.amodal_box, "abox"));
                layers.push(Layer::Box(&st.amodal_box, "pbox"));
                let hit = st.class == r.category;
                let p = st.probs.get(st.class.index()).copied().unwrap_or(f32::NAN);
                let cap = format!(
                    "<b>t={}</b> <span class=\"{}\">{} {}</span> {}<br>mask {} · box {}",
                    st.step,
                    if hit { "hit" } else { "miss" },
                    st.class.name(),
                    num(p, 2),
                    prob_bars(&st.probs),
                    st.scores.map_or("–".into(), |x| num(x.mask_iou, 2)),
                    st.scores.map_or("–".into(), |x| num(x.box_iou, 2)),
                );
                s.push_str(&frame(
                    g,
                    up,
                    &f0.image,
                    &format!("frame 0, {} step {}", row.name(), st.step),
                    &layers,
                    &cap,
                ));
            }
            w!(s, "</div>\n<table class=\"ious\"><tr><th>step t</th>");
            for st in &path.steps {
                w!(s, "<td>{}</td>", st.step);
            }
            for (k, label) in STEP_ROWS.iter().enumerate() {
                w!(s, "</tr>\n<tr><th>{label}</th>");
                for st in &path.steps {
                    w!(s, "<td>{}</td>", step_cell(k, st, r.category));
                }
            }
            w!(s, "</tr></table>\n");
        }
        w!(s, "</section>\n");
    }
    w!(s, "</section>\n");
}

/// The rows of a path's step table.
const STEP_ROWS: [&str; 5] = [
    "predicted class",
    "p(true class)",
    "ABox-IoU",
    "AMask-IoU",
    "AMask-Occ-IoU",
];

/// Row `k` of [`STEP_ROWS`] at one step (`truth`: the target's category).
fn step_cell(k: usize, st: &StepView, truth: Category) -> String {
    let score = |f: fn(&crate::metrics::Scores) -> Option<f32>| {
        st.scores
            .as_ref()
            .and_then(f)
            .map_or_else(|| "–".to_string(), |v| num(v, 3))
    };
    match k {
        0 => esc(st.class.name()),
        1 => num(st.probs.get(truth.index()).copied().unwrap_or(f32::NAN), 3),
        2 => score(|x| Some(x.box_iou)),
        3 => score(|x| Some(x.mask_iou)),
        _ => score(|x| x.occ_iou),
    }
}

/// What the index page says about the site.
pub(super) struct IndexPage<'a> {
    /// Profile name.
    pub profile: &'a str,
    /// The dataset folder as given.
    pub data: &'a str,
    /// The run folder, if any.
    pub run: Option<&'a str>,
    /// Instances listed.
    pub listed: usize,
    /// Instances in the dataset.
    pub total: usize,
    /// Image size and border.
    pub canvas: Canvas,
    /// Steps T.
    pub steps: usize,
}

/// The index page; the table body is filled by `app.js` from `data/index.js`.
pub(super) fn index_page(p: &IndexPage) -> String {
    let mut s = head(&format!("EVR · {}", p.profile), "", "index");
    w!(
        s,
        "<header><h1>EVR dataset <code>{}</code></h1>\n<p class=\"note\">{} instances · profile {} · {}×{} px frames \
         (canvas border {} px) · T = {} steps",
        esc(p.data),
        p.total,
        esc(p.profile),
        p.canvas.width,
        p.canvas.height,
        p.canvas.border,
        p.steps
    );
    if p.listed < p.total {
        w!(
            s,
            " · pages for {} of the {} instances (as selected)",
            p.listed,
            p.total
        );
    }
    w!(s, "</p>\n");
    if let Some(run) = p.run {
        w!(
            s,
            "<nav><a id=\"to-run\" href=\"run.html\">run <code>{}</code>: Table 1, figures, report</a></nav>\n",
            esc(run)
        );
    }
    w!(
        s,
        "</header>\n<main>\n<form class=\"toolbar\" id=\"filters\" autocomplete=\"off\">\
         <label>split <select id=\"f-split\"><option value=\"\">all</option></select></label>\
         <label>category <select id=\"f-category\"><option value=\"\">all</option></select></label>\
         <label>difficulty <select id=\"f-difficulty\"><option value=\"\">all</option></select></label>\
         <label>text <input id=\"f-text\" type=\"search\" placeholder=\"id or house\"></label>\
         <button type=\"button\" id=\"f-reset\">reset</button>\
         <span id=\"count\" aria-live=\"polite\"></span></form>\n\
         <table id=\"instances\"><thead><tr><th>frame 0</th>\
         <th data-key=\"id\">instance</th><th data-key=\"split\">split</th>\
         <th data-key=\"category\">category</th><th data-key=\"difficulty\">difficulty</th>\
         <th data-key=\"visibility\" class=\"n\">visibility</th><th data-key=\"distance\" class=\"n\">distance (m)</th>\
         <th data-key=\"shortest\" class=\"n\">shortest path</th><th data-key=\"paths\" class=\"n\">paths</th>\
         </tr></thead><tbody></tbody></table>\n\
         <noscript><p>The table needs JavaScript (no network: everything is in this folder).</p></noscript>\n\
         <p class=\"note\">Click a header to sort (again to reverse); the filters live in the address \
         (#…), so a link keeps them.</p>\n</main>\n<script src=\"data/index.js\"></script>\n"
    );
    s.push_str(&tail(""));
    s
}

/// A results file shown on the run page.
pub(super) struct Shown {
    /// File name in `results/`.
    pub name: String,
    /// Its text.
    pub text: String,
}

/// What the run page shows.
pub(super) struct RunPage<'a> {
    /// The run folder as given.
    pub run: &'a str,
    /// The rows: (name, trained on, tested on, predictions file).
    pub rows: Vec<(String, String, String, String)>,
    /// `report.md`, if present.
    pub report: Option<Shown>,
    /// The LaTeX tables, `table1.tex` first.
    pub tables: Vec<Shown>,
    /// Figures copied into `run/` (file names).
    pub figures: Vec<String>,
}

/// The run page: the rows, Table 1 and the other tables as text, the report, the figures.
pub(super) fn run_page(p: &RunPage) -> String {
    let mut s = head("EVR · run", "", "run");
    w!(
        s,
        "<header><nav><a href=\"index.html\">← all instances</a></nav>\n<h1>Run <code>{}</code></h1></header>\n<main>\n\
         <section id=\"rows\"><h2>Rows</h2><table class=\"rows\"><tr><th>row</th><th>trained on</th>\
         <th>tested on</th><th>predictions</th></tr>",
        esc(p.run)
    );
    for (n, tr, te, f) in &p.rows {
        w!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td><code>{}</code></td></tr>",
            esc(n),
            esc(tr),
            esc(te),
            esc(f)
        );
    }
    w!(s, "</table></section>\n");
    if p.tables.is_empty() && p.report.is_none() && p.figures.is_empty() {
        w!(
            s,
            "<p class=\"note\">The run has no results/ yet (run <code>evr eval</code>).</p>\n"
        );
    }
    for (i, t) in p.tables.iter().enumerate() {
        w!(
            s,
            "<details class=\"tex\"{}><summary>results/{}</summary><pre>{}</pre></details>\n",
            if i == 0 { " open id=\"table1\"" } else { "" },
            esc(&t.name),
            esc(&t.text)
        );
    }
    if let Some(r) = &p.report {
        w!(
            s,
            "<details class=\"report\" id=\"report\" open><summary>results/{}</summary>{}</details>\n",
            esc(&r.name),
            markdown(&r.text)
        );
    }
    if !p.figures.is_empty() {
        w!(s, "<section id=\"figures\"><h2>Figures</h2>\n");
        for f in &p.figures {
            w!(
                s,
                "<figure class=\"fig\"><img src=\"run/{0}\" alt=\"{0}\"><figcaption>results/{0}</figcaption></figure>\n",
                esc(f)
            );
        }
        w!(s, "</section>\n");
    }
    w!(s, "</main>\n");
    s.push_str(&tail(""));
    s
}

/// Inline Markdown: `code` and **bold** (on escaped text; unclosed spans close at the end).
fn inline(text: &str) -> String {
    let e = esc(text);
    let mut out = String::with_capacity(e.len());
    let (mut code, mut bold) = (false, false);
    let mut rest = e.as_str();
    while let Some(c) = rest.chars().next() {
        if c == '`' {
            out.push_str(if code { "</code>" } else { "<code>" });
            code = !code;
            rest = &rest[1..];
        } else if !code && rest.starts_with("**") {
            out.push_str(if bold { "</b>" } else { "<b>" });
            bold = !bold;
            rest = &rest[2..];
        } else {
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    if code {
        out.push_str("</code>");
    }
    if bold {
        out.push_str("</b>");
    }
    out
}

/// The cells of a Markdown table line `| a | b |`.
fn cells(line: &str) -> Vec<&str> {
    let t = line.trim();
    let t = t.strip_prefix('|').unwrap_or(t);
    let t = t.strip_suffix('|').unwrap_or(t);
    t.split('|').map(str::trim).collect()
}

/// The Markdown that `report.md` uses — headings, pipe tables, lists, paragraphs, `code`,
/// **bold** — as HTML; anything else comes out as paragraph text, never as markup.
pub(super) fn markdown(text: &str) -> String {
    let mut out = String::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut para: Vec<&str> = Vec::new();
    let flush = |para: &mut Vec<&str>, out: &mut String| {
        if !para.is_empty() {
            w!(out, "<p>{}</p>\n", inline(&para.join(" ")));
            para.clear();
        }
    };
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i].trim_end();
        let t = l.trim_start();
        if t.is_empty() {
            flush(&mut para, &mut out);
            i += 1;
        } else if let Some(level) = Some(t.bytes().take_while(|&b| b == b'#').count())
            .filter(|n| (1..=6).contains(n) && t.as_bytes().get(*n) == Some(&b' '))
        {
            flush(&mut para, &mut out);
            // The page has its own h1/h2: report headings start at h3.
            let h = (level + 2).min(6);
            w!(out, "<h{h}>{}</h{h}>\n", inline(t[level..].trim()));
            i += 1;
        } else if t.starts_with('|') {
            flush(&mut para, &mut out);
            let start = i;
            while i < lines.len() && lines[i].trim_start().starts_with('|') {
                i += 1;
            }
            let rows: Vec<Vec<&str>> = lines[start..i].iter().map(|l| cells(l)).collect();
            let is_rule = |r: &Vec<&str>| {
                r.iter()
                    .all(|c| !c.is_empty() && c.chars().all(|ch| matches!(ch, '-' | ':' | ' ')))
            };
            let (head, align, body) = match rows.get(1) {
                Some(r) if is_rule(r) => (Some(&rows[0]), Some(r), &rows[2..]),
                _ => (None, None, &rows[..]),
            };
            let style = |k: usize| match align.and_then(|a| a.get(k)) {
                Some(c) if c.ends_with(':') => " class=\"n\"",
                _ => "",
            };
            w!(out, "<table class=\"md\">");
            if let Some(h) = head {
                w!(out, "<tr>");
                for (k, c) in h.iter().enumerate() {
                    w!(out, "<th{}>{}</th>", style(k), inline(c));
                }
                w!(out, "</tr>");
            }
            for r in body {
                w!(out, "<tr>");
                for (k, c) in r.iter().enumerate() {
                    w!(out, "<td{}>{}</td>", style(k), inline(c));
                }
                w!(out, "</tr>");
            }
            w!(out, "</table>\n");
        } else if t.starts_with("- ") || t.starts_with("* ") {
            flush(&mut para, &mut out);
            w!(out, "<ul>");
            while i < lines.len() {
                let t = lines[i].trim();
                let Some(item) = t.strip_prefix("- ").or_else(|| t.strip_prefix("* ")) else {
                    break;
                };
                w!(out, "<li>{}</li>", inline(item));
                i += 1;
            }
            w!(out, "</ul>\n");
        } else {
            para.push(t);
            i += 1;
        }
    }
    flush(&mut para, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_subset() {
        let html = markdown(
            "# Title\n\nSome `x<y` and **bold** text\nwraps.\n\n| a − b | b |\n|---|---:|\n| 1 | **2** |\n\n- one\n- two\n",
        );
        assert_eq!(
            html,
            "<h3>Title</h3>\n<p>Some <code>x&lt;y</code> and <b>bold</b> text wraps.</p>\n\
             <table class=\"md\"><tr><th>a − b</th><th class=\"n\">b</th></tr>\
             <tr><td>1</td><td class=\"n\"><b>2</b></td></tr></table>\n\
             <ul><li>one</li><li>two</li></ul>\n"
        );
        // Odd text is text, never a panic (multi-byte characters next to the markers).
        for odd in [
            "#",
            "#é",
            "##",
            "é#",
            "|",
            "|é",
            "| − |\n|−|",
            "`",
            "**",
            "*é",
            "- ",
            "-é",
            "#\u{2212}",
        ] {
            let _ = markdown(odd);
        }
        assert_eq!(markdown("#no heading"), "<p>#no heading</p>\n");
    }

    #[test]
    fn escaping_and_canvas_geometry() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        let g = Geometry {
            w: 120.0,
            h: 96.0,
            b: 12.0,
        };
        // The image sits `border` pixels inside the 144×120 canvas.
        assert_eq!(
            g.image(),
            "left:8.333%;top:10.000%;width:83.333%;height:80.000%"
        );
        // A box in image coordinates moves by the border; one off the canvas is clipped.
        assert_eq!(
            g.boxed(&PixelBox::new(0.0, 0.0, 12.0, 12.0)).unwrap(),
            "left:8.333%;top:10.000%;width:8.333%;height:10.000%"
        );
        assert_eq!(
            g.boxed(&PixelBox::new(-30.0, 0.0, 0.0, 12.0)).unwrap(),
            "left:0.000%;top:10.000%;width:8.333%;height:10.000%"
        );
        assert_eq!(g.boxed(&PixelBox::EMPTY), None);
    }
}
