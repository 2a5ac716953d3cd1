use skelfuse::formats::asf_amc::read_asf_amc;
use skelfuse::formats::bvh::read_bvh;
use skelfuse::session::shared_data_dir;

#[test]
fn explore() {
    let cmu = shared_data_dir().unwrap().join("data/mocap/cmu");
    for f in ["131_01.bvh", "131_03.bvh", "01_01.bvh"] {
        let t = std::time::Instant::now();
        let c = read_bvh(cmu.join(f)).unwrap();
        let ys: Vec<f64> = c.positions[0].iter().map(|p| p.y).collect();
        let span = ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
        println!("{f}: {} frames {} s, {} joints, span0 {span:.3} {:?} | {}", c.frames(), c.frame_time_s, c.joint_names.len(), t.elapsed(), c.unit_note);
    }
    for (a, m) in [("01.asf", "01_01.amc"), ("11.asf", "11_01.amc")] {
        let t = std::time::Instant::now();
        let c = read_asf_amc(cmu.join(a), cmu.join(m)).unwrap();
        let ys: Vec<f64> = c.positions[0].iter().map(|p| p.y).collect();
        let span = ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
        println!("{m}: {} frames, {} joints, span0 {span:.3} {:?} | {}", c.frames(), c.joint_names.len(), t.elapsed(), c.unit_note);
    }
    let b = read_bvh(cmu.join("01_01.bvh")).unwrap();
    let a = read_asf_amc(cmu.join("01.asf"), cmu.join("01_01.amc")).unwrap();
    let pairs = [("Hips","root"),("LeftUpLeg","lhipjoint"),("LeftLeg","lfemur"),("LeftFoot","ltibia"),("LeftToeBase","lfoot"),("LeftToeBase_end","ltoes"),
      ("RightUpLeg","rhipjoint"),("RightLeg","rfemur"),("RightFoot","rtibia"),("RightToeBase","rfoot"),("RightToeBase_end","rtoes"),("Spine","lowerback"),("Spine1","upperback")];
    for (bn, an) in pairs {
        let (bi, ai) = (b.joint(bn).unwrap(), a.joint(an).unwrap());
        let mut mx = 0.0f64; let mut sum = 0.0;
        for k in 0..a.frames() { let d = (b.positions[k+1][bi] - a.positions[k][ai]).norm(); mx = mx.max(d); sum += d; }
        println!("{bn:>18} ~ {an:<10} mean {:.5} max {:.5} m", sum / a.frames() as f64, mx);
    }
    let rots = [("Hips","root"),("LeftUpLeg","lfemur"),("LeftLeg","ltibia"),("LeftFoot","lfoot"),("LowerBack","lowerback"),("Spine1","thorax"),("LeftArm","lhumerus"),("LeftForeArm","lradius"),("RightArm","rhumerus"),("Neck1","upperneck")];
    for (bn, an) in rots {
        let (bi, ai) = (b.joint(bn).unwrap(), a.joint(an).unwrap());
        let mut mx = 0.0f64;
        for k in 0..a.frames() { mx = mx.max(b.rotations[k+1][bi].angle_to(&a.rotations[k][ai]).to_degrees()); }
        println!("rot {bn:>12} ~ {an:<10} max {mx:.4} deg");
    }
}
