//! A small SVG drawing backend for plotters, so every paper figure also comes out as vector
//! graphics from the same drawing code as its PNG. plotters' own `SVGBackend` lives in the
//! `plotters-svg` crate, which is not in this build's offline registry; this backend covers what
//! the figures draw (lines, paths, rectangles, circles, polygons, text).
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    FontTransform,
};
use std::fmt::Write;

/// ab_glyph (the PNG text) scales a font by its ascent-to-descent height, about 1.16 em for
/// DejaVu Sans; SVG's `font-size` is the em, so the same text is this much smaller in SVG units.
const EM_PER_PX_SCALE: f64 = 0.86;

/// Draws into `out` as an SVG document; the closing tag is written when the backend is dropped.
pub struct SvgBackend<'a> {
    out: &'a mut String,
    size: (u32, u32),
}

impl<'a> SvgBackend<'a> {
    /// A `w × h` document (user units = pixels of the PNG) on a white page.
    pub fn new(out: &'a mut String, (w, h): (u32, u32)) -> SvgBackend<'a> {
        out.clear();
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\" font-family=\"DejaVu Sans, sans-serif\">"
        );
        SvgBackend { out, size: (w, h) }
    }
}

impl Drop for SvgBackend<'_> {
    fn drop(&mut self) {
        self.out.push_str("</svg>\n");
    }
}

/// `#rrggbb`.
fn hex(c: &BackendColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.rgb.0, c.rgb.1, c.rgb.2)
}

/// The paint attributes of a filled or stroked shape.
fn paint(c: &BackendColor, width: u32, fill: bool) -> String {
    if fill {
        format!("fill=\"{}\" fill-opacity=\"{:.3}\"", hex(c), c.alpha)
    } else {
        format!(
            "fill=\"none\" stroke=\"{}\" stroke-opacity=\"{:.3}\" stroke-width=\"{width}\"",
            hex(c),
            c.alpha
        )
    }
}

fn points(ps: impl IntoIterator<Item = BackendCoord>) -> String {
    ps.into_iter()
        .map(|(x, y)| format!("{x},{y}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

type Res = Result<(), DrawingErrorKind<std::fmt::Error>>;

impl SvgBackend<'_> {
    /// Appends one element (formatting into a String cannot fail).
    fn push(&mut self, element: String) -> Res {
        self.out.push_str(&element);
        self.out.push('\n');
        Ok(())
    }
}

impl DrawingBackend for SvgBackend<'_> {
    type ErrorType = std::fmt::Error;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Res {
        Ok(())
    }

    fn present(&mut self) -> Res {
        Ok(())
    }

    fn draw_pixel(&mut self, (x, y): BackendCoord, c: BackendColor) -> Res {
        if c.alpha == 0.0 {
            return Ok(());
        }
        let p = paint(&c, 0, true);
        self.push(format!(
            "<rect x=\"{x}\" y=\"{y}\" width=\"1\" height=\"1\" {p}/>"
        ))
    }

    fn draw_line<S: BackendStyle>(&mut self, a: BackendCoord, b: BackendCoord, s: &S) -> Res {
        if s.color().alpha == 0.0 {
            return Ok(());
        }
        let p = paint(&s.color(), s.stroke_width(), false);
        self.push(format!(
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" {p}/>",
            a.0, a.1, b.0, b.1
        ))
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        a: BackendCoord,
        b: BackendCoord,
        s: &S,
        fill: bool,
    ) -> Res {
        if s.color().alpha == 0.0 {
            return Ok(());
        }
        let (x0, y0) = (a.0.min(b.0), a.1.min(b.1));
        let (w, h) = ((a.0 - b.0).abs(), (a.1 - b.1).abs());
        let p = paint(&s.color(), s.stroke_width(), fill);
        self.push(format!(
            "<rect x=\"{x0}\" y=\"{y0}\" width=\"{w}\" height=\"{h}\" {p}/>"
        ))
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        s: &S,
    ) -> Res {
        if s.color().alpha == 0.0 {
            return Ok(());
        }
        let p = paint(&s.color(), s.stroke_width(), false);
        self.push(format!(
            "<polyline points=\"{}\" stroke-linejoin=\"round\" {p}/>",
            points(path)
        ))
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        (x, y): BackendCoord,
        r: u32,
        s: &S,
        fill: bool,
    ) -> Res {
        if s.color().alpha == 0.0 {
            return Ok(());
        }
        let p = paint(&s.color(), s.stroke_width(), fill);
        self.push(format!("<circle cx=\"{x}\" cy=\"{y}\" r=\"{r}\" {p}/>"))
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        s: &S,
    ) -> Res {
        if s.color().alpha == 0.0 {
            return Ok(());
        }
        let p = paint(&s.color(), 0, true);
        self.push(format!("<polygon points=\"{}\" {p}/>", points(vert)))
    }

    /// Places the text where the raster backend would: the same layout box and anchor, the
    /// baseline half the font size below the box's top (where ab_glyph draws it).
    fn draw_text<T: BackendTextStyle>(&mut self, text: &str, st: &T, pos: BackendCoord) -> Res {
        let c = st.color();
        if c.alpha == 0.0 {
            return Ok(());
        }
        let ((x0, y0), (x1, y1)) = st
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (x1 - x0, y1 - y0);
        let dx = match st.anchor().h_pos {
            HPos::Left => 0,
            HPos::Right => -w,
            HPos::Center => -w / 2,
        };
        let dy = match st.anchor().v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let baseline = (st.size() / 2.0).round() as i32;
        let t = st.transform();
        let (ox, oy) = t.transform(dx - x0, dy - y0 + baseline);
        let (x, y) = (pos.0 + ox, pos.1 + oy);
        let angle = match t {
            FontTransform::None => 0,
            FontTransform::Rotate90 => 90,
            FontTransform::Rotate180 => 180,
            FontTransform::Rotate270 => 270,
        };
        let rotate = if angle == 0 {
            String::new()
        } else {
            format!(" transform=\"rotate({angle} {x} {y})\"")
        };
        self.push(format!(
            "<text x=\"{x}\" y=\"{y}\" font-size=\"{:.1}\" fill=\"{}\" fill-opacity=\"{:.3}\"{rotate}>{}</text>",
            st.size() * EM_PER_PX_SCALE,
            hex(&c),
            c.alpha,
            escape(text)
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::{BLUE, Circle, Color, IntoDrawingArea, PathElement, RED, Text, WHITE};

    #[test]
    fn shapes_and_text_become_elements() {
        crate::figures::ensure_font(std::path::Path::new("t.svg")).unwrap();
        let mut s = String::new();
        {
            let root = SvgBackend::new(&mut s, (200, 100)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            root.draw(&PathElement::new(
                vec![(0, 0), (50, 50)],
                Color::stroke_width(&RED, 2),
            ))
            .unwrap();
            root.draw(&Circle::new((20, 20), 3, BLUE.filled())).unwrap();
            root.draw(&Text::new("a < b", (10, 10), ("sans-serif", 12)))
                .unwrap();
        }
        assert!(s.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"200\""));
        assert!(s.ends_with("</svg>\n"), "{s}");
        assert!(s.contains("fill=\"#ffffff\""), "{s}");
        assert!(s.contains("<polyline points=\"0,0 50,50\""), "{s}");
        assert!(s.contains("stroke=\"#ff0000\""), "{s}");
        assert!(s.contains("<circle cx=\"20\" cy=\"20\" r=\"3\" fill=\"#0000ff\""));
        assert!(s.contains(">a &lt; b</text>"), "{s}");
    }
}
