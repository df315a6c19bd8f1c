fn main() {
    let mut w = env_core::Walker::new(
        env_core::Model::default(),
        env_core::SimOptions {
            record_interval: None,
            ..Default::default()
        },
    )
    .unwrap();
    let secs: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(5.0);
    let s = w.run(secs);
    println!("{}", serde_json::to_string_pretty(&s).unwrap());
}
