//! `corti_cochlea`: the cochlea node of Corti (ROS 2). Takes the usual `--ros-args`.

fn main() {
    if let Err(e) = corti_ros::main_of::<corti_ros::cochlea::CochleaParams>() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
