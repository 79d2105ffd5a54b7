//! `corti_readout`: the readout node of Corti (ROS 2). Takes the usual `--ros-args`.

fn main() {
    if let Err(e) = corti_ros::main_of::<corti_ros::readout::ReadoutParams>() {
        eprintln!("error: {}", corti_ros::explain(&e));
        std::process::exit(1);
    }
}
