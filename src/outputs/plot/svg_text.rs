//! SVGs that look the same everywhere: the `<text>` elements plotters writes are replaced
//! by the outlines of the embedded DejaVu Sans glyphs (each glyph defined once, placed with
//! `<use>`), so no viewer substitutes its own font. Each text keeps its words in an
//! `aria-label`, for screen readers and searches.

use ab_glyph::{Font, FontRef, GlyphId, OutlineCurve};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// DejaVu Sans's x-height (1120 / 2048 em): plotters centres text with `dy = 0.5ex`.
const X_HEIGHT_EM: f64 = 0.547;

struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

fn fonts() -> Option<Fonts> {
    Some(Fonts {
        regular: FontRef::try_from_slice(dejavu::sans::regular()).ok()?,
        bold: FontRef::try_from_slice(dejavu::sans::bold()).ok()?,
    })
}

/// The value of attribute `name` in the tag text `tag`.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The outline of one glyph in font units, y up, as path data.
fn glyph_path(font: &FontRef, id: GlyphId) -> String {
    let Some(outline) = font.outline(id) else {
        return String::new();
    };
    let mut d = String::new();
    let mut at: Option<(f32, f32)> = None;
    for c in &outline.curves {
        let (start, end) = match c {
            OutlineCurve::Line(a, b) => ((a.x, a.y), (b.x, b.y)),
            OutlineCurve::Quad(a, _, b) => ((a.x, a.y), (b.x, b.y)),
            OutlineCurve::Cubic(a, _, _, b) => ((a.x, a.y), (b.x, b.y)),
        };
        if at != Some(start) {
            if at.is_some() {
                d.push('Z');
            }
            let _ = write!(d, "M{} {}", start.0, start.1);
        }
        match c {
            OutlineCurve::Line(_, b) => {
                let _ = write!(d, "L{} {}", b.x, b.y);
            }
            OutlineCurve::Quad(_, p, b) => {
                let _ = write!(d, "Q{} {} {} {}", p.x, p.y, b.x, b.y);
            }
            OutlineCurve::Cubic(_, p, r, b) => {
                let _ = write!(d, "C{} {} {} {} {} {}", p.x, p.y, r.x, r.y, b.x, b.y);
            }
        }
        at = Some(end);
    }
    if at.is_some() {
        d.push('Z');
    }
    d
}

/// Replaces every `<text …>…</text>` of `svg` by glyph outlines. Returns `svg` unchanged if
/// the embedded font cannot be read (it always can; the fallback keeps a figure usable).
pub fn text_to_paths(svg: &str) -> String {
    let Some(fonts) = fonts() else {
        return svg.to_string();
    };
    let mut used: BTreeMap<(bool, u16), String> = BTreeMap::new();
    let mut body = String::with_capacity(svg.len());
    let mut rest = svg;
    while let Some(k) = rest.find("<text ") {
        body.push_str(&rest[..k]);
        let Some(close) = rest[k..].find('>') else {
            break;
        };
        let tag = &rest[k..k + close + 1];
        let Some(end) = rest[k + close + 1..].find("</text>") else {
            break;
        };
        let text = unescape(rest[k + close + 1..k + close + 1 + end].trim());
        rest = &rest[k + close + 1 + end + "</text>".len()..];
        let bold = attr(tag, "font-weight") == Some("bold");
        let font = if bold { &fonts.bold } else { &fonts.regular };
        let num = |n: &str| {
            attr(tag, n)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        let (x, y, size) = (num("x"), num("y"), num("font-size"));
        let upem = font.units_per_em().unwrap_or(2048.0) as f64;
        let scale = size / upem;
        // Lay the glyphs out with their advances and kerning.
        let ids: Vec<GlyphId> = text.chars().map(|c| font.glyph_id(c)).collect();
        let mut pen = Vec::with_capacity(ids.len());
        let mut width = 0.0f64;
        for (i, &id) in ids.iter().enumerate() {
            if i > 0 {
                width += font.kern_unscaled(ids[i - 1], id) as f64;
            }
            pen.push(width);
            width += font.h_advance_unscaled(id) as f64;
        }
        let start = match attr(tag, "text-anchor") {
            Some("middle") => x - 0.5 * width * scale,
            Some("end") => x - width * scale,
            _ => x,
        };
        let baseline = y + size
            * match attr(tag, "dy") {
                Some("0.76em") => 0.76,
                Some("0.5ex") => 0.5 * X_HEIGHT_EM,
                Some("-0.5ex") => -0.5 * X_HEIGHT_EM,
                _ => 0.0,
            };
        let mut g = format!("<g aria-label=\"{}\"", escape(&text));
        for a in ["fill", "opacity", "transform"] {
            if let Some(v) = attr(tag, a) {
                let _ = write!(g, " {a}=\"{v}\"");
            }
        }
        g.push('>');
        for (&id, &p) in ids.iter().zip(&pen) {
            let key = (bold, id.0);
            if used
                .entry(key)
                .or_insert_with(|| glyph_path(font, id))
                .is_empty()
            {
                continue;
            }
            let _ = write!(
                g,
                "<use href=\"#g{}{}\" transform=\"translate({:.2} {:.2}) scale({:.6} {:.6})\"/>",
                if bold { "b" } else { "r" },
                id.0,
                start + p * scale,
                baseline,
                scale,
                -scale
            );
        }
        g.push_str("</g>");
        body.push_str(&g);
    }
    body.push_str(rest);
    // The glyphs, once each, right after the opening <svg …> tag.
    let mut defs = String::from("<defs>");
    for ((bold, id), d) in &used {
        if !d.is_empty() {
            let _ = write!(
                defs,
                "<path id=\"g{}{id}\" d=\"{d}\"/>",
                if *bold { "b" } else { "r" }
            );
        }
    }
    defs.push_str("</defs>\n");
    match body
        .find("<svg")
        .and_then(|s| body[s..].find('>').map(|e| s + e + 1))
    {
        Some(at) => {
            let mut out = body[..at].to_string();
            out.push('\n');
            out.push_str(&defs);
            out.push_str(&body[at..]);
            out
        }
        None => body,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_becomes_glyphs_and_keeps_its_words() {
        let svg = "<svg width=\"10\" height=\"10\">\n<text x=\"5\" y=\"2\" dy=\"0.76em\" text-anchor=\"middle\" font-family=\"sans-serif\" font-size=\"12\" opacity=\"1\" fill=\"#000000\" transform=\"rotate(270, 5, 2)\">\nv / v_cr &amp; k\n</text>\n</svg>\n";
        let out = text_to_paths(svg);
        assert!(!out.contains("<text"), "{out}");
        assert!(out.contains("aria-label=\"v / v_cr &amp; k\""), "{out}");
        assert!(out.contains("transform=\"rotate(270, 5, 2)\""));
        // 'v' is drawn twice from one definition.
        let v = fonts().unwrap().regular.glyph_id('v').0;
        assert_eq!(out.matches(&format!("href=\"#gr{v}\"")).count(), 2);
        assert_eq!(out.matches(&format!("id=\"gr{v}\"")).count(), 1);
    }
}
