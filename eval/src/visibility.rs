//! How visible a synthetic frame's pipe is, measured from the generator
//! itself: the scene is rendered twice, with its pipe and without it (the
//! same floor, water, distractors and sensor seed), and the pipe's
//! footprint is compared with the frame's noise and with the floor's own
//! texture. It tells a detector's misses on frames whose pipe hardly
//! changes the image from its misses on frames where the pipe is plain.

use pipetrack_capture::synth::{self, SceneSpec, SynthFrame};

/// The visibility of one frame's pipe; all levels are 8-bit luma (Rec. 601
/// weights of the sRGB values).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visibility {
    /// The generator's fraction of the pipe's length in view that is neither
    /// buried nor occluded.
    pub visible_fraction: f64,
    /// Median over the visible pipe's pixels (the generator's mask) of
    /// |luma with the pipe − luma without it| in the clean image (water
    /// included; sensor noise, marine snow and JPEG not). The no-pipe image
    /// is first scaled by the median ratio of the two images outside the
    /// mask, since auto-exposure sees a different mean without the pipe.
    pub step: f32,
    /// 1.4826 × the median absolute deviation of (delivered frame − clean
    /// frame) over all pixels: sensor noise, snow and JPEG.
    pub noise: f32,
    /// 1.4826 × the median absolute deviation of the no-pipe clean image's
    /// luma: the floor's own variation.
    pub clutter: f32,
}

/// Scratch frames for [`measure`], reused between calls.
pub struct Renders {
    with: SynthFrame,
    without: SynthFrame,
}

impl Renders {
    /// Buffers for `width`×`height` scenes (others are reallocated on use).
    pub fn new(width: u32, height: u32) -> Self {
        Renders {
            with: SynthFrame::new(width, height),
            without: SynthFrame::new(width, height),
        }
    }

    /// The scene of the last [`measure`] call as rendered with its pipe:
    /// the delivered frame, the clean frame, the mask and the truth.
    pub fn with_pipe(&self) -> &SynthFrame {
        &self.with
    }
}

/// The visibility of `spec`'s pipe, or `None` when the frame shows no pipe
/// (no pipe in the spec, or none in view) or no pixel of it is visible.
pub fn measure(spec: &SceneSpec, renders: &mut Renders) -> Option<Visibility> {
    let Renders { with, without } = renders;
    synth::render(spec, with);
    if !with.truth.pipe_present || !with.mask.contains(&1) {
        return None;
    }
    let mut bare = spec.clone();
    bare.pipe = None;
    synth::render(&bare, without);
    let (lw, l0, fw) = (
        luma(&with.clean.data),
        luma(&without.clean.data),
        luma(&with.frame.data),
    );
    let mut ratios: Vec<f32> = lw
        .iter()
        .zip(&l0)
        .zip(&with.mask)
        .filter(|((_, &b), &m)| m == 0 && b > 4.0)
        .map(|((&a, &b), _)| a / b)
        .collect();
    let gain = if ratios.is_empty() { 1.0 } else { median(&mut ratios) };
    let mut steps: Vec<f32> = lw
        .iter()
        .zip(&l0)
        .zip(&with.mask)
        .filter(|(_, &m)| m != 0)
        .map(|((&a, &b), _)| (a - gain * b).abs())
        .collect();
    let noise: Vec<f32> = fw.iter().zip(&lw).map(|(a, b)| a - b).collect();
    Some(Visibility {
        visible_fraction: with.truth.visible_fraction,
        step: median(&mut steps),
        noise: mad_sigma(&noise),
        clutter: mad_sigma(&l0),
    })
}

fn luma(rgb: &[u8]) -> Vec<f32> {
    rgb.chunks_exact(3)
        .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
        .collect()
}

/// The upper median (the element at index len / 2 once sorted); `v` is
/// reordered. Not called on empty slices.
fn median(v: &mut [f32]) -> f32 {
    let m = v.len() / 2;
    *v.select_nth_unstable_by(m, f32::total_cmp).1
}

/// 1.4826 × the median absolute deviation: a Gaussian's σ, robust to
/// outliers.
fn mad_sigma(v: &[f32]) -> f32 {
    let mut c = v.to_vec();
    let m = median(&mut c);
    let mut d: Vec<f32> = v.iter().map(|x| (x - m).abs()).collect();
    1.4826 * median(&mut d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_capture::synth::PipeSpec;

    fn plain(pipe: Option<PipeSpec>) -> SceneSpec {
        SceneSpec::plain(160, 120, pipe)
    }

    #[test]
    fn no_pipe_has_no_visibility() {
        assert_eq!(measure(&plain(None), &mut Renders::new(160, 120)), None);
    }

    #[test]
    fn a_plain_pipe_stands_out_and_turbid_water_hides_it() {
        let pipe = PipeSpec::straight(0.0, 0.0, 30.0, 160, 120);
        let mut renders = Renders::new(160, 120);
        let clear = measure(&plain(Some(pipe.clone())), &mut renders).expect("pipe in view");
        // No sensor noise and a flat floor in the plain scene.
        assert_eq!(clear.noise, 0.0);
        assert!(clear.clutter < 2.0, "{clear:?}");
        assert!(clear.step > 10.0, "{clear:?}");
        assert_eq!(clear.visible_fraction, 1.0);
        // The same pipe behind a veil of backscatter: the step shrinks.
        let mut murky = plain(Some(pipe));
        murky.water.attenuation = [1.5, 1.5, 1.5];
        murky.water.veil = [0.3, 0.35, 0.3];
        murky.water.backscatter = 1.0;
        let murky = measure(&murky, &mut renders).expect("pipe in view");
        assert!(murky.step < 0.7 * clear.step, "{murky:?} against {clear:?}");
    }

    #[test]
    fn median_and_mad_follow_their_rules() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 3.0);
        // Deviations from the median 2: 1, 0, 1, 98 → median 1.
        assert!((mad_sigma(&[1.0, 2.0, 3.0, 100.0, 2.0]) - 1.4826 * 1.0).abs() < 1e-5);
    }
}
