//! Visual output: a pair exported as GLB re-reads with the `gltf` crate with the expected
//! parts and finite bounds, and the HTML report holds the histograms and the gallery.

mod common;

use bimanus::dataset::read::Table;
use bimanus::report::gltf::PART_NAMES;
use bimanus::report::{export_pair, write_report, ReportOptions};
use std::path::PathBuf;
use std::sync::OnceLock;

/// A small dataset (box and cylinder, few samples, shake test on), written once per test run.
fn dataset() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let work = common::temp_dir("report", "dataset");
        let objects = work.join("objects");
        common::copy_bundled_objects(&objects, &["box", "cylinder"]);
        let out = work.join("out");
        let schedule = "[sample_points]\npoints_per_side = 12\n[close_fingers.pso]\nparticles = 8\niterations = 6\n";
        let summary = common::run_quiet(&objects, schedule, &out, 3);
        assert!(summary.failures.is_empty(), "{:?}", summary.failures);
        assert!(summary.pairs > 0, "the tiny schedule gave no pairs");
        out
    })
}

fn first_pair(object: &str) -> (String, usize) {
    let t = Table::read(&dataset().join(format!("pairs/object={object}/part-0.parquet"))).unwrap();
    let id = t.strings("pair_id").unwrap()[0].clone();
    let contacts = t.floats("contacts_right").unwrap()[0] + t.floats("contacts_left").unwrap()[0];
    (id, contacts as usize)
}

type Bounds = ([f32; 3], [f32; 3]);

fn position_bounds(doc: &gltf::Document, node_name: &str) -> Bounds {
    let node = doc.nodes().find(|n| n.name() == Some(node_name)).unwrap();
    let prim = node.mesh().unwrap().primitives().next().unwrap();
    let b = prim.bounding_box();
    (b.min, b.max)
}

#[test]
fn exported_pair_rereads_with_all_parts_and_finite_bounds() {
    let (pair, contacts) = first_pair("box");
    let path = dataset().parent().unwrap().join("pair.glb");
    export_pair(dataset(), &pair, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    let glb = gltf::Gltf::from_slice(&bytes).expect("a valid glTF 2.0 binary");
    let doc = &glb.document;
    assert_eq!(doc.nodes().count(), PART_NAMES.len(), "one node per part");
    assert_eq!(doc.meshes().count(), PART_NAMES.len(), "one mesh per part");
    assert_eq!(doc.materials().count(), PART_NAMES.len());
    let scene = doc.default_scene().expect("a default scene");
    let names: Vec<_> = scene.nodes().map(|n| n.name().unwrap_or("").to_string()).collect();
    assert_eq!(names, PART_NAMES);
    let bin = glb.blob.as_ref().expect("a BIN chunk");
    for a in doc.accessors() {
        let view = a.view().unwrap();
        assert!(view.offset() + view.length() <= bin.len(), "accessor past the buffer");
        for v in [a.min(), a.max()].into_iter().flatten() {
            for x in v.as_array().unwrap() {
                assert!(x.as_f64().unwrap().is_finite(), "non-finite bound {x}");
            }
        }
    }
    for m in doc.meshes() {
        for p in m.primitives() {
            assert_eq!(p.mode(), gltf::mesh::Mode::Triangles);
            assert!(p.get(&gltf::Semantic::Positions).unwrap().min().is_some());
            let colour = p.material().pbr_metallic_roughness().base_color_factor();
            assert!(colour.iter().all(|c| (0.0..=1.0).contains(c)));
        }
    }
    // Contacts: one 12-triangle cube per contact.
    let contact_mesh = doc.meshes().find(|m| m.name() == Some("contacts")).unwrap();
    let indices = contact_mesh.primitives().next().unwrap().indices().unwrap().count();
    assert_eq!(indices, contacts * 12 * 3);
    // The object is centred on its centre of mass and both hands reach it.
    let (olo, ohi) = position_bounds(doc, "object");
    assert!(
        (0..3).all(|k| olo[k] < 0.0 && ohi[k] > 0.0),
        "object not centred: {olo:?} {ohi:?}"
    );
    for hand in ["right_hand", "left_hand"] {
        let (lo, hi) = position_bounds(doc, hand);
        let gap = (0..3)
            .map(|k| (lo[k] - ohi[k]).max(olo[k] - hi[k]).max(0.0))
            .fold(0.0f32, f32::max);
        assert!(gap < 0.01, "{hand} is {gap} m from the object");
    }
    // Distinct colours per part.
    let colours: Vec<_> = doc
        .materials()
        .map(|m| {
            m.pbr_metallic_roughness()
                .base_color_factor()
                .map(|c| (c * 100.0) as i32)
        })
        .collect();
    for (i, a) in colours.iter().enumerate() {
        assert!(colours[i + 1..].iter().all(|b| b != a), "two parts share a colour");
    }
}

#[test]
fn export_of_an_unknown_pair_fails_naming_it() {
    let path = dataset().parent().unwrap().join("none.glb");
    let e = export_pair(dataset(), "box/R9999-L9999", &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("box/R9999-L9999"), "{e}");
    let e = export_pair(dataset(), "nothing/R0000-L0001", &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nothing"), "{e}");
}

#[test]
fn report_has_histograms_with_bars_and_a_gallery_of_embedded_scenes() {
    let dir = dataset().parent().unwrap().join("report");
    let s = write_report(
        dataset(),
        &dir,
        &ReportOptions {
            per_end: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert_eq!(s.objects, 2);
    assert!(s.pairs > 0 && !s.gallery.is_empty());
    for metric in [
        "shape_complementarity",
        "fc_residual",
        "sigma_min",
        "torque_t",
        "score",
        "shake_max_translation",
        "shake_max_rotation",
    ] {
        let start = html
            .find(&format!("<figure class=\"hist\" data-metric=\"{metric}\">"))
            .unwrap_or_else(|| panic!("no histogram of {metric}"));
        let figure = &html[start..start + html[start..].find("</figure>").unwrap()];
        assert!(figure.contains("<svg"), "{metric}: no SVG");
        let bars: Vec<f64> = figure
            .split("<rect")
            .skip(1)
            .filter(|r| r.contains("fill=\"#4C72B0\""))
            .map(|r| {
                let h = r.split("height=\"").nth(1).unwrap();
                h[..h.find('"').unwrap()].parse().unwrap()
            })
            .collect();
        assert!(bars.iter().any(|h| *h > 0.0), "{metric}: no bar of non-zero height");
    }
    assert!(html.contains("id=\"objects\"") && html.contains("<td>box</td>") && html.contains("<td>cylinder</td>"));
    assert!(html.contains("shake pass rate"));
    // Gallery: a card and an embedded scene per pair, the same bytes as glb/.
    for (k, pair) in s.gallery.iter().enumerate() {
        assert!(html.contains(&format!("data-pair=\"{pair}\"")), "no card for {pair}");
        let glb = std::fs::read(dir.join("glb").join(bimanus::report::html::glb_file_name(pair))).unwrap();
        let embedded = format!("id=\"glb-{}\">{}</script>", k + 1, bimanus::report::html::base64(&glb));
        assert!(html.contains(&embedded), "scene of {pair} not embedded");
    }
    assert!(html.contains("bimanus-viewer"), "viewer script missing");
    assert!(!html.contains("<script src"), "the page must not load scripts");
    assert!(s.html_bytes < 20 << 20);
}

#[test]
fn base64_matches_the_standard_alphabet() {
    use bimanus::report::html::base64;
    assert_eq!(base64(b""), "");
    assert_eq!(base64(b"f"), "Zg==");
    assert_eq!(base64(b"fo"), "Zm8=");
    assert_eq!(base64(b"foo"), "Zm9v");
    assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
}

#[test]
fn report_has_a_hand_preview_per_side_with_every_c_shape() {
    let dir = dataset().parent().unwrap().join("report-hands");
    let s = write_report(dataset(), &dir, &ReportOptions::default()).unwrap();
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(
        html.contains("<h2>Hands</h2><div id=\"hand-preview\">"),
        "no hand section"
    );
    assert_eq!(
        s.hand_previews,
        bimanus::hand::Side::BOTH.to_vec(),
        "a preview per side"
    );
    let hands = common::rh8d();
    for side_enum in bimanus::hand::Side::BOTH {
        let side = side_enum.as_str();
        let id = format!("glb-hand-{side}");
        assert!(html.contains(&format!("data-glb=\"{id}\"")), "{side}: no viewer canvas");
        let bytes = bimanus::report::preview::side_preview_glb(&hands, side_enum).unwrap();
        let embedded = format!("id=\"{id}\">{}</script>", bimanus::report::html::base64(&bytes));
        assert!(html.contains(&embedded), "{side}: the preview scene is not embedded");
        let glb = gltf::Gltf::from_slice(&bytes).unwrap_or_else(|e| panic!("{side}: {e}"));
        let names: Vec<String> = glb
            .document
            .nodes()
            .filter_map(|n| n.name().map(String::from))
            .collect();
        for k in 0..hands.c_shapes.len() {
            for part in [
                "contact_links",
                "surface_points",
                "c_shape",
                "palm_x_approach",
                "palm_y_finger",
                "palm_z_across",
            ] {
                let name = format!("c{k}_{side}_{part}");
                assert!(
                    names.contains(&name),
                    "{side}: the scene has no {name} (nodes {names:?})"
                );
            }
        }
        let other = if side == "right" { "left" } else { "right" };
        assert!(
            !names.iter().any(|n| n.contains(other)),
            "{side}: the scene holds the {other} hand"
        );
        let section = &html[html.find(&format!("data-side=\"{side}\"")).unwrap()..];
        let table = &section[..section.find("</table>").unwrap()];
        assert_eq!(
            table.matches("<tr><td>").count(),
            hands.c_shapes.len(),
            "{side}: one table row per C-shape"
        );
    }
}
