//! MCAP recording of episodes with Foxglove's well-known schemas (DESIGN §5).
