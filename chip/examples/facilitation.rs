//! The paper's facilitation module on the emulated chip: a steady spike
//! source drives a non-spiking leaf whose voltage a spiking root integrates,
//! so the root's rate rises gradually. Prints the root's spike count per
//! 50-step window, and with `--save FILE` writes the image
//! (`chip/examples/facilitation.img` is this image, kept current by a test).
//!
//! `cargo run -p chip --example facilitation [-- --save FILE]`

use chip::{networks, Chip, SnipRegistry};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let image = networks::facilitation();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, path] = &args[..] {
        if flag == "--save" {
            image.save(path.as_ref())?;
            return Ok(());
        }
    }
    let root = image.lookup("root").ok_or("the image names its root")?;
    let mut chip = Chip::new(&image, &SnipRegistry::builtin())?;
    println!("steps      root spikes");
    for window in 0..8 {
        let before = chip.spike_count(root)?;
        chip.run(50)?;
        let n = chip.spike_count(root)? - before;
        println!("{:>4}–{:<4}  {}", window * 50 + 1, window * 50 + 50, "#".repeat(n as usize));
    }
    Ok(())
}
