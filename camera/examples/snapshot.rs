//! Render the standard scene from a head 1 m before the target and save it as a PNG.
//!
//! `cargo run --release -p camera --example snapshot -- out.png [width height]`

use nalgebra::Isometry3;

use camera::{Camera, Image, Mount, Noise, Renderer, Stage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).map_or("vision_snapshot.png", String::as_str);
    let w = args.get(2).map_or(Ok(320), |s| s.parse())?;
    let h = args.get(3).map_or(Ok(240), |s| s.parse())?;
    let camera = Camera::with_hfov(w, h, 60.0);
    let scene = Stage::ahead(1.0, 1.55);
    let head = Isometry3::translation(0.0, 0.0, 1.55);
    let mut image = Image::new(w, h);
    Renderer::new(camera).render(
        &scene,
        &Mount::default().camera_in_world(&head),
        Some(Noise {
            sigma: 3.0,
            seed: 1,
        }),
        &mut image.view_mut(),
    )?;
    image.save_png(path)?;
    println!("wrote {path}");
    Ok(())
}
