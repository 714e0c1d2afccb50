//! The self-contained page: `assets/viewer.{html,css,js}` with the scene's data inside.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use base64::Engine;

use fastrod_core::StrainComponent;
use serde_json::{Value, json};

use crate::ViewError;
use crate::encode::{
    Blob, DISPLAY_BITS, POSITION_BITS, Quantisation, align_sign, decode_quantised, quaternion,
};
use crate::scene::{LayerRole, Scene};
use crate::style;

const TEMPLATE: &str = include_str!("../assets/viewer.html");
const CSS: &str = include_str!("../assets/viewer.css");
const SCRIPT: &str = include_str!("../assets/viewer.js");

/// What [`write_html`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct HtmlSummary {
    /// The page.
    pub path: PathBuf,
    /// Size of the page \[bytes\].
    pub bytes: usize,
    /// Size of the packed arrays before deflate \[bytes\].
    pub raw_bytes: usize,
    /// Size of the packed arrays after deflate, before base64 \[bytes\].
    pub compressed_bytes: usize,
    /// Frames.
    pub frames: usize,
    /// Layers.
    pub layers: usize,
    /// Largest position error of the quantisation \[m\] (half a code step).
    pub position_resolution: f64,
}

impl std::fmt::Display for HtmlSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({:.2} MB: {} layers × {} frames; positions kept to {:.1} µm)",
            self.path.display(),
            self.bytes as f64 / 1e6,
            self.layers,
            self.frames,
            self.position_resolution * 1e6
        )
    }
}

/// The strain components the page plots: the free ones of every arm in the scene.
pub(crate) fn plotted_components(scene: &Scene) -> Vec<StrainComponent> {
    StrainComponent::ALL
        .into_iter()
        .filter(|c| {
            scene
                .layers()
                .iter()
                .filter_map(|l| l.arm.as_ref())
                .any(|a| a.arm.free_strains().contains(*c))
        })
        .collect()
}

/// The page's label and unit of a strain component.
pub(crate) fn component_label(c: StrainComponent) -> (&'static str, &'static str) {
    let label = ["κ1", "κ2", "κ3", "ν1", "ν2", "ν3"][c.index()];
    (label, if c.is_curvature() { "1/m" } else { "–" })
}

/// Fills `{{NAME}}` placeholders of `template` in one left-to-right pass (inserted text is
/// not searched again, so data cannot inject a placeholder).
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let extra: usize = values.iter().map(|(_, v)| v.len()).sum();
    let mut out = String::with_capacity(template.len() + extra);
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        let Some(len) = rest[start..].find("}}") else {
            break;
        };
        let key = &rest[start + 2..start + len];
        out.push_str(&rest[..start]);
        match values.iter().find(|(k, _)| *k == key) {
            Some((_, v)) => out.push_str(v),
            None => out.push_str(&rest[start..start + len + 2]),
        }
        rest = &rest[start + len + 2..];
    }
    out.push_str(rest);
    out
}

fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Packs the scene's arrays and describes them: the `meta` object the page reads.
fn pack(scene: &Scene) -> (Value, crate::encode::Packed, f64) {
    let t = scene.frames();
    let (lo, hi) = scene.bounding_box();
    let pad = 1e-6 * scene.length_scale();
    let position_q = Quantisation::spanning(
        &[lo[0] - pad, lo[1] - pad, lo[2] - pad],
        &[hi[0] + pad, hi[1] + pad, hi[2] + pad],
        POSITION_BITS,
    );
    let unit_q = Quantisation::spanning(&[-1.0; 4], &[1.0; 4], DISPLAY_BITS);
    let components = plotted_components(scene);
    let mut blob = Blob::default();
    blob.f32("time", scene.time());
    let mut layers = Vec::new();
    let mut strain_resolution: Vec<f64> = vec![0.0; components.len()];
    let mut strain_range: Vec<(f64, f64)> =
        vec![(f64::INFINITY, f64::NEG_INFINITY); components.len()];
    for (i, layer) in scene.layers().iter().enumerate() {
        let id = format!("L{i}");
        let mut entry = json!({
            "name": layer.name,
            "file": layer.file,
            "role": layer.role.name(),
            "color": style::layer_color(scene, i).hex(),
            "truth_like": style::is_truth_like(scene, i),
        });
        if let Some(track) = &layer.arm {
            let arm = &track.arm;
            let n = arm.elements();
            let sampled = director_elements(n);
            let m = sampled.len();
            let mut x = Vec::with_capacity(t * 3 * (n + 1));
            let mut q = Vec::with_capacity(t * 4 * m);
            let mut previous = vec![[1.0, 0.0, 0.0, 0.0]; m];
            for (f, p) in track.postures.iter().enumerate() {
                x.extend(p.position.iter().flat_map(|v| v.0));
                for (i, &k) in sampled.iter().enumerate() {
                    // continuous in time per element, and at t = 0 along the arm
                    let reference = if f == 0 && i > 0 {
                        previous[i - 1]
                    } else {
                        previous[i]
                    };
                    let qk = align_sign(quaternion(&p.lab_from_material[k].0), &reference);
                    previous[i] = qk;
                    q.extend(qk);
                }
            }
            blob.quantised(&format!("{id}.x"), &x, 3 * (n + 1), 3, &position_q);
            blob.quantised(&format!("{id}.q"), &q, 4 * m, 4, &unit_q);
            let mut strains = serde_json::Map::new();
            for (ci, c) in components.iter().enumerate() {
                let len = c.grid_len(n);
                let values: Vec<f64> = track
                    .strains
                    .iter()
                    .flat_map(|s| (0..len).map(move |j| s.get(*c, j)))
                    .collect();
                let sq = Quantisation::fitting(&values, 1, DISPLAY_BITS);
                strain_resolution[ci] = strain_resolution[ci].max(sq.resolution());
                for v in values.iter().filter(|v| v.is_finite()) {
                    strain_range[ci].0 = strain_range[ci].0.min(*v);
                    strain_range[ci].1 = strain_range[ci].1.max(*v);
                }
                let name = format!("{id}.{}", c.name());
                blob.quantised(&name, &values, len, 1, &sq);
                strains.insert(c.name().into(), Value::String(name));
            }
            entry["arm"] = json!({
                "name": arm.name(),
                "elements": n,
                "length": arm.length(),
                "s_node": arm.node_arc_lengths(),
                "s_element": arm.element_centres(),
                "radius": arm.element_radius(),
                "marker_s": arm.marker_arc_lengths(),
                "director_elements": sampled,
                "base": arm.base().position.0,
            });
            entry["position"] = json!(format!("{id}.x"));
            entry["quaternion"] = json!(format!("{id}.q"));
            entry["strain"] = Value::Object(strains);
            if layer.role == LayerRole::Estimate && arm.marker_count() > 0 {
                let m = arm.marker_count();
                let mx: Vec<f64> = (0..t)
                    .flat_map(|f| track.marker_poses(f).into_iter().flat_map(|p| p.position.0))
                    .collect();
                blob.quantised(&format!("{id}.mx"), &mx, 3 * m, 3, &position_q);
                entry["model_markers"] = json!(format!("{id}.mx"));
            }
        }
        if let Some(markers) = &layer.markers {
            let m = markers.marker_s.len();
            let mut mx = Vec::with_capacity(t * 3 * m);
            let mut mq = Vec::with_capacity(t * 4 * m);
            let mut valid = Vec::with_capacity(t * m);
            let mut previous = vec![[1.0, 0.0, 0.0, 0.0]; m];
            for f in &markers.frames {
                for (j, last) in previous.iter_mut().enumerate() {
                    let ok = f.valid[j]
                        && f.position[j].is_finite()
                        && f.lab_from_material[j].is_finite();
                    valid.push(u8::from(ok));
                    if ok {
                        mx.extend(f.position[j].0);
                        *last = align_sign(quaternion(&f.lab_from_material[j].0), last);
                    } else {
                        // an occluded marker keeps its last pose: no jump to encode
                        mx.extend([f64::NAN; 3]);
                    }
                    mq.extend(*last);
                }
            }
            fill_gaps(&mut mx, 3 * m);
            blob.quantised(&format!("{id}.mx"), &mx, 3 * m, 3, &position_q);
            blob.quantised(&format!("{id}.mq"), &mq, 4 * m, 4, &unit_q);
            blob.u8(&format!("{id}.valid"), &valid);
            entry["markers"] = json!({
                "count": m,
                "s": markers.marker_s,
                "position": format!("{id}.mx"),
                "quaternion": format!("{id}.mq"),
                "valid": format!("{id}.valid"),
            });
        }
        if let Some(e) = &layer.error {
            blob.f32(&format!("{id}.e"), e);
            entry["error"] = json!(format!("{id}.e"));
        }
        if let Some(ce) = scene.centreline_error(i) {
            blob.f32(&format!("{id}.ce"), &ce.mean);
            blob.f32(&format!("{id}.tip"), &ce.tip);
            entry["centreline_error"] = json!(format!("{id}.ce"));
            entry["tip_error"] = json!(format!("{id}.tip"));
        }
        layers.push(entry);
    }
    let packed = blob.finish();
    let vertical = scene.up_axis();
    let comps: Vec<Value> = components
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let (label, unit) = component_label(*c);
            let (a, b) = strain_range[ci];
            json!({
                "name": c.name(), "label": label, "unit": unit,
                "curvature": c.is_curvature(),
                "range": if a.is_finite() { json!([a, b]) } else { json!([0.0, 0.0]) },
                "resolution": strain_resolution[ci],
            })
        })
        .collect();
    let meta = json!({
        "generator": format!("fastrod-view {}", env!("CARGO_PKG_VERSION")),
        "title": scene.title,
        "frames": t,
        "time": "time",
        "length": scene.length_scale(),
        "bbox": [lo.0, hi.0],
        "vertical": vertical,
        "layers": layers,
        "reference": scene.reference(),
        "components": comps,
        "precision": {
            "position_m": position_q.resolution(),
            "quaternion": unit_q.resolution(),
        },
        "arrays": packed.arrays,
        "raw_bytes": packed.raw_bytes,
        "compressed_bytes": packed.compressed_bytes,
    });
    (meta, packed, position_q.resolution())
}

/// Most elements whose directors the page carries: a tube's frame turns smoothly along the
/// arm (by `κ·Δs` between samples), so the page interpolates between these.
pub(crate) const DIRECTOR_SAMPLES: usize = 33;

/// The elements whose directors the page stores: all of a short arm, else
/// [`DIRECTOR_SAMPLES`] spread evenly from the first to the last.
pub(crate) fn director_elements(n: usize) -> Vec<usize> {
    if n <= DIRECTOR_SAMPLES {
        return (0..n).collect();
    }
    let m = DIRECTOR_SAMPLES;
    (0..m)
        .map(|i| ((i * (n - 1)) as f64 / (m - 1) as f64).round() as usize)
        .collect()
}

/// Occluded markers (NaN) take the value of the last seen frame (the first seen one before
/// that), so that the time differences stay small; the page hides them by `valid`.
fn fill_gaps(values: &mut [f64], per_frame: usize) {
    let frames = values.len() / per_frame;
    for j in 0..per_frame {
        let first = (0..frames)
            .map(|t| values[t * per_frame + j])
            .find(|v| v.is_finite())
            .unwrap_or(0.0);
        let mut last = first;
        for t in 0..frames {
            let v = &mut values[t * per_frame + j];
            if v.is_finite() {
                last = *v;
            } else {
                *v = last;
            }
        }
    }
}

/// The page of `scene` as text.
///
/// # Errors
/// [`ViewError::NoLayers`] for an empty scene.
pub fn html_page(scene: &Scene) -> Result<(String, HtmlSummary), ViewError> {
    if scene.layers().is_empty() {
        return Err(ViewError::NoLayers);
    }
    let (meta, packed, position_resolution) = pack(scene);
    // `<` only occurs inside JSON strings, where `\u003c` means the same: the block can
    // then never close its <script> element early
    let meta_text = meta.to_string().replace('<', "\\u003c");
    let title = escape_html(&scene.title);
    let page = fill(
        TEMPLATE,
        &[
            ("TITLE", &title),
            ("CSS", CSS),
            ("META", &meta_text),
            ("DATA", &packed.base64),
            ("SCRIPT", SCRIPT),
        ],
    );
    let summary = HtmlSummary {
        path: PathBuf::new(),
        bytes: page.len(),
        raw_bytes: packed.raw_bytes,
        compressed_bytes: packed.compressed_bytes,
        frames: scene.frames(),
        layers: scene.layers().len(),
        position_resolution,
    };
    Ok((page, summary))
}

/// Writes the page of `scene` to `path` (through a temporary file in the same folder, so
/// that a reader never sees half a page).
///
/// # Errors
/// [`ViewError::NoLayers`] for an empty scene, [`ViewError::Io`] when the file cannot be
/// written.
pub fn write_html(scene: &Scene, path: &Path) -> Result<HtmlSummary, ViewError> {
    let (page, mut summary) = html_page(scene)?;
    crate::write_atomically(path, page.as_bytes())?;
    summary.path = path.to_path_buf();
    Ok(summary)
}

/// The data of a page, decoded as the page decodes it (see [`read_page`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PageData {
    /// The page's description of the scene: layers, arms, components, precision, and the
    /// table of arrays.
    pub meta: Value,
    /// Every array by name: quantised ones as their values, `f32` ones widened, bytes as
    /// numbers.
    pub arrays: BTreeMap<String, Vec<f64>>,
}

/// The text between `<script … id="{id}">` and the next `</script>`.
fn script_block<'a>(page: &'a str, id: &str) -> Result<&'a str, ViewError> {
    let tag = format!("id=\"{id}\">");
    let start = page
        .find(&tag)
        .ok_or_else(|| ViewError::Page(format!("no <script id=\"{id}\"> block")))?
        + tag.len();
    let end = page[start..]
        .find("</script>")
        .ok_or_else(|| ViewError::Page(format!("the block `{id}` does not end")))?;
    Ok(&page[start..start + end])
}

/// Reads back the data of a page written by [`write_html`], as its script does (the same
/// base64, inflate and prediction steps): for tests and for tools that check a page.
///
/// # Errors
/// [`ViewError::Page`] naming what is missing or malformed.
pub fn read_page(page: &str) -> Result<PageData, ViewError> {
    let bad = |m: &str| ViewError::Page(m.to_string());
    let meta: Value = serde_json::from_str(script_block(page, "fastrod-meta")?)
        .map_err(|e| ViewError::Page(format!("the description is not JSON: {e}")))?;
    let compressed = base64::engine::general_purpose::STANDARD
        .decode(script_block(page, "fastrod-data")?.trim())
        .map_err(|e| ViewError::Page(format!("the data is not base64: {e}")))?;
    let mut raw = Vec::new();
    flate2::read::ZlibDecoder::new(&compressed[..])
        .read_to_end(&mut raw)
        .map_err(|e| ViewError::Page(format!("the data does not inflate: {e}")))?;
    let mut arrays = BTreeMap::new();
    for a in meta["arrays"]
        .as_array()
        .ok_or_else(|| bad("no table of arrays"))?
    {
        let name = a["name"]
            .as_str()
            .ok_or_else(|| bad("an array without a name"))?;
        let (n, off) = (
            a["count"].as_u64().unwrap_or(0) as usize,
            a["offset"].as_u64().unwrap_or(0) as usize,
        );
        let values = match a["type"].as_str() {
            Some("f32") => raw.get(off..off + 4 * n).map(|b| {
                b.chunks_exact(4)
                    .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                    .collect()
            }),
            Some("u8") => raw
                .get(off..off + n)
                .map(|b| b.iter().map(|v| f64::from(*v)).collect()),
            Some("v8") => decode_quantised(&raw, a),
            _ => None,
        }
        .ok_or_else(|| ViewError::Page(format!("array `{name}` cannot be decoded")))?;
        arrays.insert(name.to_string(), values);
    }
    Ok(PageData { meta, arrays })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_filled_once() {
        let t = "<a>{{X}}</a>{{Y}}{{UNKNOWN}}{{";
        let out = fill(t, &[("X", "{{Y}}"), ("Y", "y")]);
        assert_eq!(out, "<a>{{Y}}</a>y{{UNKNOWN}}{{");
    }

    #[test]
    fn directors_are_sampled_from_base_to_tip() {
        assert_eq!(director_elements(5), vec![0, 1, 2, 3, 4]);
        let e = director_elements(100);
        assert_eq!((e.len(), e[0], e[32]), (33, 0, 99));
        assert!(e.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn gaps_take_the_last_seen_value() {
        let mut v = vec![f64::NAN, 1.0, 2.0, f64::NAN, f64::NAN, 5.0];
        fill_gaps(&mut v, 2);
        assert_eq!(v, vec![2.0, 1.0, 2.0, 1.0, 2.0, 5.0]);
    }
}
