//! `corti_stimulus`: the stimulus node of Corti (ROS 2). Takes the usual `--ros-args`.

fn main() {
    if let Err(e) = corti_ros::main_of::<corti_ros::stimulus::StimulusParams>() {
        eprintln!("error: {}", corti_ros::explain(&e));
        std::process::exit(1);
    }
}
