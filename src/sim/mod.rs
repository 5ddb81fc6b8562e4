//! Closed-loop episodes: a DC-motor robot in rapier2d tracks a plan; realised energy, rates,
//! LOS state and collisions are measured (DESIGN §4).
