//! A SNIP of your own: Rust code registered by name, which an image then
//! names. This one runs at the management phase every 10 steps, reads a
//! compartment's voltage through the SNIP API and doubles its bias while the
//! voltage stays below 1000.
//!
//! `cargo run -p chip --example custom_snip`

use chip::types::{BiasExp, BiasMant, CoreAddr, CxAddr, Decay, RefractDelay, VthMant};
use chip::{snip::RunState, Chip, CoreImage, CxProfile, Image, Phase, Snip, SnipCtx, SnipError, SnipRegistry};

#[derive(Default)]
struct Booster {
    mant: i16,
}

impl Snip for Booster {
    fn phase(&self) -> Phase {
        Phase::Mgmt
    }
    fn guard(&self, run: &RunState) -> bool {
        run.time_step.is_multiple_of(10)
    }
    fn run(&mut self, ctx: &mut SnipCtx<'_>) -> Result<(), SnipError> {
        let cx = CxAddr::new(0, 0, 0);
        if ctx.probe_v(cx)? < 1000 && self.mant < 2048 {
            self.mant = (self.mant * 2).max(1);
            ctx.set_bias(cx, BiasMant::new(self.mant).expect("≤ 4095"), BiasExp::new(0).expect("0"))?;
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    let leaky = CxProfile::lif(Decay::new(4095)?, Decay::new(512)?, RefractDelay::new(1)?);
    core.add_cx(leaky, VthMant::new(131_071)?, BiasMant::new(0)?, BiasExp::new(0)?);
    let mut image = Image::new("booster", 1);
    image.cores.push(core);
    image.snips.push("booster".into());

    let mut registry = SnipRegistry::builtin();
    registry.register("booster", || Box::<Booster>::default());
    let mut chip = Chip::new(&image, &registry)?;
    for _ in 0..8 {
        chip.run(10)?;
        println!("step {:>3}: v = {}", chip.time(), chip.v(CxAddr::new(0, 0, 0))?);
    }
    Ok(())
}
