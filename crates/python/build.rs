fn main() {
    wiresort_build::link_mujoco_rpath();
    wiresort_build::link_libtorch_rpath();
}
