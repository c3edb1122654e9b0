# Flow of the Goland flutter benchmark (incompressible, rho = 1.02 kg/m^3).
airspeed_ms: 120.0
airspeeds_ms: [120.0]
envelope_airspeeds_ms: [120.0]
air_density_kgm3: 1.02
speed_of_sound_ms: 340.0
mach: 0.0
