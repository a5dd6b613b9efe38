fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let r = uavmec::env::bench::bench_env(args[0], args[1], args[2], 1);
    println!("{}", serde_json::to_string(&r).unwrap());
}
