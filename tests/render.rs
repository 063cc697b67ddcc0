//! The viewer rendered without a screen: `pipesnake view --screenshot` under Xvfb (Mesa's
//! software Vulkan where there is no GPU), and a check of the picture. Built only with the
//! `render` feature; `.ci/run` installs Xvfb and Mesa and runs it.
#![cfg(feature = "render")]

use std::process::Command;

fn decode(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap();
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width, info.height, px)
}

#[test]
fn screenshot_of_the_paper_scene_mid_climb() {
    let out = std::env::temp_dir().join(format!("pipesnake-render-{}.png", std::process::id()));
    let _ = std::fs::remove_file(&out);
    let bin = env!("CARGO_BIN_EXE_pipesnake");
    let args = [
        "view",
        "--screenshot",
        out.to_str().unwrap(),
        "--frames",
        "40",
        "--size",
        "640x360",
    ];
    let has_display = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty());
    let o = if has_display {
        Command::new(bin).args(args).output().unwrap()
    } else {
        Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x720x24", bin])
            .args(args)
            .output()
            .expect("xvfb-run (Debian package xvfb) is needed to render without a screen")
    };
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("mean frame time"));
    let (w, h, px) = decode(&out);
    assert_eq!((w, h), (640, 360));
    // Not blank: many distinct colours.
    let mut distinct: Vec<[u8; 3]> = px
        .iter()
        .map(|p| [p[0] & 0xF0, p[1] & 0xF0, p[2] & 0xF0])
        .collect();
    distinct.sort();
    distinct.dedup();
    assert!(distinct.len() > 40, "only {} colours", distinct.len());
    // The sponge rings (orange) and the snake's joint markers (red) are in view...
    let orange = px
        .iter()
        .filter(|p| p[0] > 170 && p[1] > 80 && p[1] < 190 && p[2] < 80)
        .count();
    assert!(orange > 50, "no orange rings in view ({orange} px)");
    // ...and the metal pipes (light grey, brighter than the background's blue-grey is not
    // required: grey with little saturation).
    let grey = px
        .iter()
        .filter(|p| {
            let (mx, mn) = (
                *p.iter().max().unwrap() as i32,
                *p.iter().min().unwrap() as i32,
            );
            mx > 90 && mx - mn < 18
        })
        .count();
    assert!(grey > 500, "no pipes in view ({grey} px)");
}

#[test]
fn without_a_display_it_says_so() {
    let o = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .arg("view")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("needs a display") && err.contains("xvfb-run"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}
