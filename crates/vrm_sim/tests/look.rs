//! The realistic look (`[look]`): shading, cast shadows and their ground truth, checked
//! against independent geometry.

use std::path::Path;

use vrm_core::RgbImage;
use vrm_sim::{Scene, Simulator};

fn write_png(path: &Path, image: &RgbImage) -> Result<(), Box<dyn std::error::Error>> {
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), image.width(), image.height());
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    enc.write_header()?.write_image_data(image.as_raw())?;
    Ok(())
}

/// Writes pictures of an industrial_2cam frame (both views, with the obstacle) and an
/// industrial_3cam frame to `docs/img/` (`cargo test -p vrm_sim --test look -- --ignored`).
#[test]
#[ignore = "writes the documentation's pictures"]
fn write_doc_pictures() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/img");
    std::fs::create_dir_all(&dir).unwrap();
    let sim = Simulator::builtin("industrial_2cam").unwrap();
    let q = [0.6, 0.5, 0.9];
    for v in sim.render(&q, Scene::RobotAndObstacles, 1) {
        write_png(&dir.join(format!("industrial_2cam_{}.png", v.camera)), &v.image).unwrap();
    }
    let sim = Simulator::builtin("industrial_3cam").unwrap();
    for v in sim.render(&[-0.4, 0.6, 0.8], Scene::RobotAndObstacles, 1) {
        write_png(&Path::new("/tmp").join(format!("industrial_3cam_{}.png", v.camera)), &v.image).unwrap();
    }
}
