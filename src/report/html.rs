//! A self-contained HTML report of a dataset: run summary, per-object counts, metric
//! histograms (inline SVG drawn with plotters), the shake test's pass rate and slip, and a
//! gallery of the best and worst pairs, each with an offline WebGL viewer of its GLB
//! (embedded as base64, since browsers block `file://` fetches; also written to `glb/`).

use super::gltf::{manifest_hands, SceneSource};
use super::preview::side_preview_glb;
use crate::dataset::read::{self as data, data_err, Table};
use crate::dataset::Manifest;
use crate::error::{Error, Result};
use crate::hand::{HandPair, Side};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// The viewer script embedded in the page.
const VIEWER_JS: &str = include_str!("viewer.js");

/// Fill colour of histogram bars (the test looks for it).
pub const BAR_COLOUR: RGBColor = RGBColor(0x4c, 0x72, 0xb0);

/// How many pairs the gallery shows at most, and the page's size limit for embedded scenes.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Best and worst pairs by score shown (each).
    pub per_end: usize,
    /// Embedded GLB bytes stop growing past this (the page stays below ~20 MB).
    pub max_embedded_bytes: usize,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            per_end: 4,
            max_embedded_bytes: 12 << 20,
        }
    }
}

/// What the report holds.
#[derive(Debug, Default)]
pub struct ReportSummary {
    pub objects: usize,
    pub grasps: usize,
    pub pairs: usize,
    pub histograms: usize,
    pub gallery: Vec<String>,
    /// The sides whose hand preview scene the page embeds.
    pub hand_previews: Vec<Side>,
    pub html_bytes: usize,
}

/// One pair's figures, across all objects.
#[derive(Clone, Debug)]
struct PairRow {
    pair_id: String,
    sc: f64,
    fc: f64,
    sigma: f64,
    torque: f64,
    score: f64,
    shake_tested: bool,
    shake_passed: bool,
    slip_m: f64,
    rot_rad: f64,
}

struct ObjectRow {
    id: String,
    triangles: f64,
    extent: Vec<f64>,
    grasps_right: f64,
    grasps_left: f64,
    pairs: usize,
    tested: usize,
    passed: usize,
    best_score: f64,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn axis_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// A histogram of the finite `values` as an SVG string; `None` when there are none.
pub fn histogram_svg(title: &str, x_label: &str, values: &[f64]) -> Option<String> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let (mut lo, mut hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if hi - lo < 1e-12 {
        let pad = lo.abs().max(1e-3) * 0.05;
        lo -= pad;
        hi += pad;
    }
    let bins = (v.len() as f64).sqrt().ceil().clamp(5.0, 30.0) as usize;
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for x in &v {
        counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    let ymax = counts.iter().copied().max().unwrap_or(1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (420, 260)).into_drawing_area();
        let draw = || -> std::result::Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let mut chart = ChartBuilder::on(&root)
                .caption(format!("{title} (n = {})", v.len()), ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(44)
                .build_cartesian_2d(lo..hi, 0u32..ymax + ymax.div_ceil(10))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_desc(x_label)
                .y_desc("pairs")
                .x_labels(5)
                .x_label_formatter(&|x| axis_label(*x))
                .draw()?;
            chart.draw_series(counts.iter().enumerate().filter(|(_, c)| **c > 0).map(|(i, &c)| {
                let x0 = lo + i as f64 * w;
                Rectangle::new([(x0, 0), (x0 + w, c)], BAR_COLOUR.filled())
            }))?;
            root.present()?;
            Ok(())
        };
        draw().ok()?;
    }
    Some(svg)
}

fn read_rows(
    dataset: &crate::dataset::Dataset,
    scan: &crate::dataset::Scan,
) -> Result<(Vec<ObjectRow>, Vec<PairRow>, usize)> {
    let mut objects = Vec::new();
    let mut pairs = Vec::new();
    let mut grasps_total = 0;
    for id in scan.complete.keys() {
        let Some(o) = Table::read_object(dataset, "objects", id)? else {
            continue;
        };
        if let Some(g) = Table::read_object(dataset, "grasps", id)? {
            grasps_total += g.rows();
        }
        let mut row = ObjectRow {
            id: id.clone(),
            triangles: o.floats("triangle_count")?.first().copied().unwrap_or(f64::NAN),
            extent: o.vector("extent_m", 0).unwrap_or_default(),
            grasps_right: o.floats("grasps_right")?.first().copied().unwrap_or(0.0),
            grasps_left: o.floats("grasps_left")?.first().copied().unwrap_or(0.0),
            pairs: 0,
            tested: 0,
            passed: 0,
            best_score: f64::NAN,
        };
        if let Some(p) = Table::read_object(dataset, "pairs", id)? {
            let (ids, sc, fc, sigma, torque, score) = (
                p.strings("pair_id")?,
                p.floats("shape_complementarity")?,
                p.floats("fc_residual")?,
                p.floats("sigma_min")?,
                p.floats("torque_t")?,
                p.floats("score")?,
            );
            let (tested, passed) = (p.bools("shake_tested")?, p.bools("shake_passed")?);
            let (slip, rot) = (
                p.floats("shake_max_translation_m")?,
                p.floats("shake_max_rotation_rad")?,
            );
            for i in 0..p.rows() {
                pairs.push(PairRow {
                    pair_id: ids[i].clone(),
                    sc: sc[i],
                    fc: fc[i],
                    sigma: sigma[i],
                    torque: torque[i],
                    score: score[i],
                    shake_tested: tested[i],
                    shake_passed: passed[i],
                    slip_m: slip[i],
                    rot_rad: rot[i],
                });
                if score[i].is_finite() && !(row.best_score >= score[i]) {
                    row.best_score = score[i];
                }
            }
            row.pairs = p.rows();
            row.tested = tested.iter().filter(|x| **x).count();
            row.passed = passed.iter().filter(|x| **x).count();
        }
        objects.push(row);
    }
    Ok((objects, pairs, grasps_total))
}

/// Gallery picks: (pair index, labels), best and worst by score first, then the best by each
/// metric; each pair once.
fn pick_gallery(pairs: &[PairRow], per_end: usize) -> Vec<(usize, Vec<String>)> {
    let mut picks: Vec<(usize, Vec<String>)> = Vec::new();
    let add = |i: usize, label: String, picks: &mut Vec<(usize, Vec<String>)>| match picks
        .iter_mut()
        .find(|(j, _)| *j == i)
    {
        Some((_, l)) => l.push(label),
        None => picks.push((i, vec![label])),
    };
    let ranked = |key: &dyn Fn(&PairRow) -> f64, descending: bool| -> Vec<usize> {
        let mut idx: Vec<usize> = (0..pairs.len()).filter(|&i| key(&pairs[i]).is_finite()).collect();
        idx.sort_by(|&a, &b| {
            let o = key(&pairs[a]).total_cmp(&key(&pairs[b]));
            (if descending { o.reverse() } else { o }).then_with(|| pairs[a].pair_id.cmp(&pairs[b].pair_id))
        });
        idx
    };
    let by_score = ranked(&|p| p.score, true);
    for (rank, &i) in by_score.iter().take(per_end).enumerate() {
        add(i, format!("best score #{}", rank + 1), &mut picks);
    }
    for (rank, &i) in by_score.iter().rev().take(per_end).enumerate() {
        add(i, format!("worst score #{}", rank + 1), &mut picks);
    }
    let metrics: [(&str, &dyn Fn(&PairRow) -> f64, bool); 4] = [
        ("best shape complementarity", &|p| p.sc, true),
        ("lowest fc_residual", &|p| p.fc, false),
        ("best sigma_min", &|p| p.sigma, true),
        ("best torque_t", &|p| p.torque, true),
    ];
    for (label, key, desc) in metrics {
        if let Some(&i) = ranked(key, desc).first() {
            add(i, label.to_string(), &mut picks);
        }
    }
    picks
}

/// A file name for a pair's GLB (`/` is not allowed in names).
pub fn glb_file_name(pair_id: &str) -> String {
    let safe: String = pair_id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{safe}.glb")
}

const STYLE: &str = r#"
body{font-family:system-ui,sans-serif;margin:0 auto;max-width:1320px;padding:12px 20px;color:#222}
h1{margin:4px 0 8px;font-size:22px} h2{font-size:18px;border-bottom:1px solid #ccc;margin-top:28px}
.top{display:flex;gap:20px;align-items:flex-start;flex-wrap:wrap}
table{border-collapse:collapse;font-size:13px} td,th{border:1px solid #ddd;padding:3px 7px;text-align:right}
th{background:#f2f2f2} td:first-child,th:first-child{text-align:left}
.hists{display:flex;flex-wrap:wrap;gap:10px} figure{margin:0}
.gallery{display:flex;flex-wrap:wrap;gap:14px} .card{border:1px solid #ccc;border-radius:6px;padding:6px;width:400px}
.card canvas,.featured canvas{display:block;background:#f7f7f7;border-radius:4px;cursor:grab}
.labels{font-size:12px;color:#555} .legend span{display:inline-block;width:11px;height:11px;margin:0 4px 0 10px;vertical-align:middle}
.small{font-size:12px;color:#555}
.card table{font-size:11px;width:100%} .card td,.card th{padding:2px 3px}
"#;

fn legend() -> String {
    let item = |c: [f32; 4], name: &str| {
        format!(
            "<span style=\"background:rgb({},{},{})\"></span>{name}",
            (c[0] * 255.0) as u8,
            (c[1] * 255.0) as u8,
            (c[2] * 255.0) as u8
        )
    };
    use super::gltf::*;
    format!(
        "<div class=\"legend small\">{}{}{}{}{}</div>",
        item(OBJECT_COLOUR, "object"),
        item(RIGHT_HAND_COLOUR, "right hand"),
        item(LEFT_HAND_COLOUR, "left hand"),
        item(CONTACT_COLOUR, "contacts + normals"),
        item(TORQUE_COLOUR, "torque eigenvector force part")
    )
}

/// A gallery scene: the pair's row index, its labels, and its glTF binary in base64.
type Scene = (usize, Vec<String>, String);

/// `a / b` as a percentage, or a dash when `b` is 0.
fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "–".to_string()
    } else {
        format!("{:.1} %", 100.0 * a as f64 / b as f64)
    }
}

/// A canvas the viewer script fills with the scene in the script element `scene_id`.
fn viewer(scene_id: &str, w: u32, ht: u32) -> String {
    format!("<canvas class=\"viewer\" width=\"{w}\" height=\"{ht}\" data-glb=\"{scene_id}\"></canvas>")
}

/// Writes `dir/index.html` (and `dir/glb/*.glb`) for the dataset at `out`.
pub fn write_report(out: &Path, dir: &Path, opts: &ReportOptions) -> Result<ReportSummary> {
    let (dataset, scan) = data::open(out)?;
    let manifest = data::manifest(out).ok();
    for (id, why) in &scan.damaged {
        eprintln!("report: object {id} left out, damaged: {why}");
    }
    let (objects, pairs, grasps) = read_rows(&dataset, &scan)?;
    let glb_dir = dir.join("glb");
    std::fs::create_dir_all(&glb_dir).map_err(|e| Error::io(&glb_dir, e))?;
    let mut summary = ReportSummary {
        objects: objects.len(),
        grasps,
        pairs: pairs.len(),
        ..Default::default()
    };
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>bimanus report</title><style>{STYLE}</style></head><body>\n"
    );
    let _ = write!(h, "<h1>bimanus report: {}</h1>\n", esc(&out.display().to_string()));
    // Summary and featured viewer side by side.
    write_summary(&mut h, manifest.as_ref(), scan.damaged.len(), &summary, &pairs);
    // The hand previews' bytes come out of the embedding budget before the gallery's.
    let hand_previews = hand_previews(out, manifest.as_ref());
    let gallery_opts = ReportOptions {
        max_embedded_bytes: opts.max_embedded_bytes.saturating_sub(hand_previews.bytes()),
        ..opts.clone()
    };
    let scenes = gallery_scenes(out, &glb_dir, &pairs, &gallery_opts)?;
    write_featured(&mut h, &scenes, &pairs);
    write_objects(&mut h, &objects);
    write_metrics(&mut h, &pairs, &mut summary);
    write_shake(&mut h, &pairs, &mut summary);
    write_gallery(&mut h, &scenes, &pairs, &mut summary);
    write_hands(&mut h, &hand_previews, &mut summary);
    write_scripts(&mut h, &scenes);
    let index = dir.join("index.html");
    std::fs::write(&index, &h).map_err(|e| Error::io(&index, e))?;
    summary.html_bytes = h.len();
    if summary.html_bytes > 20 << 20 {
        return Err(data_err(&index, "report is larger than 20 MB"));
    }
    Ok(summary)
}

/// The run's key figures as a table.
fn write_summary(
    h: &mut String,
    manifest: Option<&Manifest>,
    damaged: usize,
    summary: &ReportSummary,
    pairs: &[PairRow],
) {
    let tested = pairs.iter().filter(|p| p.shake_tested).count();
    let passed = pairs.iter().filter(|p| p.shake_passed).count();
    let _ = write!(h, "<div class=\"top\"><div id=\"summary\"><table>");
    let mut kv = |k: &str, v: String| {
        let _ = write!(h, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(&v));
    };
    if let Some(m) = manifest {
        kv("hands", m.hands.name.clone());
        kv("schedule", m.schedule_path.clone());
        kv("seed", m.seed.to_string());
        kv("failed objects", m.failures.len().to_string());
        kv("run seconds", fmt(m.seconds));
    }
    kv("damaged objects (left out)", damaged.to_string());
    kv("objects", summary.objects.to_string());
    kv("grasps", summary.grasps.to_string());
    kv("pairs", summary.pairs.to_string());
    kv("shake tested", tested.to_string());
    kv("shake passed", passed.to_string());
    kv("shake pass rate", pct(passed, tested));
    let normalised = pairs.iter().filter(|p| p.score.is_finite()).count();
    kv("pairs with a score", normalised.to_string());
    let _ = write!(h, "</table></div>\n");
}

/// The gallery's scenes, each written to `glb_dir`; embedded (base64) up to the byte budget.
fn gallery_scenes(out: &Path, glb_dir: &Path, pairs: &[PairRow], opts: &ReportOptions) -> Result<Vec<Scene>> {
    let picks = pick_gallery(pairs, opts.per_end);
    let mut source = if picks.is_empty() {
        None
    } else {
        Some(SceneSource::open(out)?)
    };
    let mut scenes = Vec::new();
    let mut embedded = 0usize;
    for (i, labels) in &picks {
        let p = &pairs[*i];
        let bytes = source.as_mut().expect("opened when picks exist").pair_glb(&p.pair_id)?;
        let file = glb_dir.join(glb_file_name(&p.pair_id));
        std::fs::write(&file, &bytes).map_err(|e| Error::io(&file, e))?;
        if embedded + bytes.len() > opts.max_embedded_bytes && !scenes.is_empty() {
            continue;
        }
        embedded += bytes.len();
        scenes.push((*i, labels.clone(), base64(&bytes)));
    }
    Ok(scenes)
}

/// The featured viewer (the first gallery scene) beside the summary.
fn write_featured(h: &mut String, scenes: &[Scene], pairs: &[PairRow]) {
    if let Some((i, labels, _)) = scenes.first() {
        let p = &pairs[*i];
        let _ = write!(
            h,
            "<div class=\"featured\" id=\"featured\">{}<div class=\"labels\">{} — {} (drag to orbit, wheel to zoom)</div>{}</div>\n",
            viewer("glb-0", 640, 440),
            esc(&p.pair_id),
            esc(&labels.join(", ")),
            legend()
        );
    }
    let _ = write!(h, "</div>\n");
}

/// Per-object counts.
fn write_objects(h: &mut String, objects: &[ObjectRow]) {
    let _ = write!(h, "<h2>Objects</h2><table id=\"objects\"><tr><th>object</th><th>triangles</th><th>extent (m)</th><th>grasps R</th><th>grasps L</th><th>pairs</th><th>shake tested</th><th>shake passed</th><th>pass rate</th><th>best score</th></tr>");
    for o in objects {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&o.id),
            o.triangles,
            o.extent.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(" × "),
            o.grasps_right,
            o.grasps_left,
            o.pairs,
            o.tested,
            o.passed,
            pct(o.passed, o.tested),
            fmt(o.best_score)
        );
    }
    let _ = write!(h, "</table>\n");
}

/// One histogram figure (or a note that the values hold no finite number).
fn write_figure(h: &mut String, summary: &mut ReportSummary, key: &str, title: &str, x: &str, v: &[f64]) {
    match histogram_svg(title, x, v) {
        Some(svg) => {
            summary.histograms += 1;
            let _ = write!(h, "<figure class=\"hist\" data-metric=\"{key}\">{svg}</figure>");
        }
        None => {
            let _ = write!(
                h,
                "<figure class=\"hist empty\" data-metric=\"{key}\"><p>{}: no finite values</p></figure>",
                esc(title)
            );
        }
    }
}

/// Metric histograms.
fn write_metrics(h: &mut String, pairs: &[PairRow], summary: &mut ReportSummary) {
    let _ = write!(h, "<h2>Metrics</h2><p class=\"small\">Distributions over all {} pairs (cf. the paper's Fig. 4). Score combines the normalised force closure, dexterity and torque terms.</p><div class=\"hists\" id=\"metric-histograms\">", pairs.len());
    let col = |f: &dyn Fn(&PairRow) -> f64| -> Vec<f64> { pairs.iter().map(f).collect() };
    let metric_hists: [(&str, &str, Vec<f64>); 5] = [
        ("shape_complementarity", "shape complementarity (R + L)", col(&|p| p.sc)),
        ("fc_residual", "force closure residual", col(&|p| p.fc)),
        ("sigma_min", "sigma_min of G", col(&|p| p.sigma)),
        ("torque_t", "torque t", col(&|p| p.torque)),
        ("score", "score", col(&|p| p.score)),
    ];
    for (key, title, v) in &metric_hists {
        write_figure(h, summary, key, title, key, v);
    }
    let _ = write!(h, "</div>\n");
}

/// The shake test's pass rate and slip histograms.
fn write_shake(h: &mut String, pairs: &[PairRow], summary: &mut ReportSummary) {
    let tested = pairs.iter().filter(|p| p.shake_tested).count();
    let passed = pairs.iter().filter(|p| p.shake_passed).count();
    let _ = write!(
        h,
        "<h2>Shake test</h2><p>{passed} of {tested} tested pairs passed ({}); {} pairs were not tested.</p><div class=\"hists\" id=\"shake-histograms\">",
        pct(passed, tested),
        pairs.len() - tested
    );
    let of_tested =
        |f: &dyn Fn(&PairRow) -> f64| -> Vec<f64> { pairs.iter().filter(|p| p.shake_tested).map(f).collect() };
    let slip = of_tested(&|p| p.slip_m * 1e3);
    let rot = of_tested(&|p| p.rot_rad.to_degrees());
    write_figure(
        h,
        summary,
        "shake_max_translation",
        "object slip (max translation)",
        "mm",
        &slip,
    );
    write_figure(
        h,
        summary,
        "shake_max_rotation",
        "object slip (max rotation)",
        "degrees",
        &rot,
    );
    let _ = write!(h, "</div>\n");
}

/// The gallery cards, one viewer each.
fn write_gallery(h: &mut String, scenes: &[Scene], pairs: &[PairRow], summary: &mut ReportSummary) {
    let _ = write!(h, "<h2>Gallery</h2><p class=\"small\">The best and worst pairs by score and the best by each metric. Each scene is also in <code>glb/</code>. Drag to orbit, wheel to zoom.</p>{}<div class=\"gallery\" id=\"gallery\">", legend());
    for (k, (i, labels, _)) in scenes.iter().enumerate() {
        let p = &pairs[*i];
        summary.gallery.push(p.pair_id.clone());
        let _ = write!(
            h,
            "<div class=\"card\" data-pair=\"{}\">{}<div><b>{}</b></div><div class=\"labels\">{}</div><table><tr><th>score</th><th>SC</th><th>fc_residual</th><th>sigma_min</th><th>torque_t</th><th>shake</th></tr><tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr></table><div class=\"small\"><a href=\"glb/{}\">glb</a></div></div>",
            esc(&p.pair_id),
            viewer(&format!("glb-{}", k + 1), 388, 300),
            esc(&p.pair_id),
            esc(&labels.join(", ")),
            fmt(p.score),
            fmt(p.sc),
            fmt(p.fc),
            fmt(p.sigma),
            fmt(p.torque),
            if !p.shake_tested { "not tested" } else if p.shake_passed { "passed" } else { "failed" },
            esc(&glb_file_name(&p.pair_id)),
        );
    }
    let _ = write!(h, "</div>\n");
}

/// The hand pair of the run and each side's preview scene (`bimanus hand preview`, one row per
/// side), or why they are left out.
struct HandPreviews(std::result::Result<(HandPair, Vec<(Side, Result<Vec<u8>>)>), String>);

impl HandPreviews {
    /// The scenes' total size.
    fn bytes(&self) -> usize {
        self.0.as_ref().map_or(0, |(_, scenes)| {
            scenes.iter().map(|(_, s)| s.as_ref().map_or(0, Vec::len)).sum()
        })
    }
}

fn hand_previews(out: &Path, manifest: Option<&Manifest>) -> HandPreviews {
    let Some(manifest) = manifest else {
        return HandPreviews(Err("the dataset has no manifest naming its hands".into()));
    };
    HandPreviews(match manifest_hands(out, manifest) {
        Ok(hands) => {
            let scenes = Side::BOTH
                .into_iter()
                .map(|side| (side, side_preview_glb(&hands, side)))
                .collect();
            Ok((hands, scenes))
        }
        Err(e) => {
            eprintln!("report: hand preview left out: {e}");
            Err(e.to_string())
        }
    })
}

/// The hand section: per side, one viewer of the hand at each C-shape configuration's
/// preshape (one column each) and a table of the configurations; or why it is left out.
fn write_hands(h: &mut String, previews: &HandPreviews, summary: &mut ReportSummary) {
    let _ = write!(h, "<h2>Hands</h2><div id=\"hand-preview\">");
    let (hands, scenes) = match &previews.0 {
        Ok(loaded) => loaded,
        Err(why) => {
            let _ = write!(h, "<p class=\"small\">Hand preview left out: {}</p></div>\n", esc(why));
            return;
        }
    };
    let _ = write!(h, "<p class=\"small\">Profile <code>{}</code> ({}). One column per C-shape configuration, most closed first: the hand at the configuration's preshape (contact links in the hand's colour, other links grey), the C-shape's outline (green), the palm frame's axes (red approach, green fingers, blue across) and the hand surface points sampled on the contact links (magenta). The same scene as <code>bimanus hand preview</code>.</p>", esc(&hands.profile_path.display().to_string()), esc(&hands.name));
    for (side, scene) in scenes {
        let name = side.as_str();
        match scene {
            Ok(bytes) => {
                let id = format!("glb-hand-{name}");
                let _ = write!(
                    h,
                    "<div class=\"hand-side\" data-side=\"{name}\"><h3>{name} hand</h3>{}{}</div><script type=\"application/octet-stream\" id=\"{id}\">{}</script>\n",
                    viewer(&id, 900, 300),
                    c_shape_table(hands, *side),
                    base64(bytes)
                );
                summary.hand_previews.push(*side);
            }
            Err(e) => {
                let _ = write!(
                    h,
                    "<p class=\"small\">{name} hand preview left out: {}</p>",
                    esc(&e.to_string())
                );
            }
        }
    }
    let _ = write!(h, "</div>\n");
}

/// One side's C-shape configurations: radii, width, palm offset, and its preshape joint values.
fn c_shape_table(hands: &HandPair, side: Side) -> String {
    let hand = hands.hand(side);
    let mut t = format!(
        "<table class=\"c-shapes\"><tr><th>C-shape</th><th>inner radius (m)</th><th>outer radius (m)</th><th>width (m)</th><th>palm offset (m)</th><th>preshape (rad)</th></tr>"
    );
    for (k, c) in hands.c_shapes.iter().enumerate() {
        let per_joint: Vec<String> = hand.preshape_overrides[k]
            .iter()
            .map(|(j, v)| format!("{} {v:.3}", hand.model.joints[*j].name))
            .collect();
        let preshape = std::iter::once(format!("{:.3}", c.preshape))
            .chain(per_joint)
            .collect::<Vec<_>>()
            .join(", ");
        let _ = write!(
            t,
            "<tr><td>{k}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td></tr>",
            c.inner_radius,
            c.outer_radius,
            c.width,
            c.palm_offset_m,
            esc(&preshape)
        );
    }
    let _ = write!(
        t,
        "</table><div class=\"small\">{} contact links, {} surface points.</div>",
        hand.contact_links.len(),
        hand.surface_points.len()
    );
    t
}

/// The scene data and the viewer script; the featured viewer (glb-0) shares the first
/// gallery scene's bytes.
fn write_scripts(h: &mut String, scenes: &[Scene]) {
    for (k, (_, _, b64)) in scenes.iter().enumerate() {
        let _ = write!(
            h,
            "<script type=\"application/octet-stream\" id=\"glb-{}\">{b64}</script>\n",
            k + 1
        );
    }
    if !scenes.is_empty() {
        let _ = write!(h, "<script>document.getElementById('featured').querySelector('canvas').setAttribute('data-glb','glb-1');</script>\n");
    }
    let _ = write!(h, "<script>\n{VIEWER_JS}\n</script>\n</body></html>\n");
}
