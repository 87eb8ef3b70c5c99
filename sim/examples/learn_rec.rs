fn main() {
    let f = std::env::args().nth(1).unwrap();
    let rec: namo::learn::Recording = serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
    println!("still point {:?}", namo::learn::still_point(&rec.poses));
    let e = namo::learn::identify(&rec, &namo::learn::Options::default()).unwrap();
    println!("{e:?}");
}
