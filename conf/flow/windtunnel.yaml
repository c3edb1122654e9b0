# Flow condition of the design point (DNW-NWB, atmospheric).
airspeed_ms: 30.0          # design airspeed U_inf [m/s]; training model
airspeeds_ms: [30.0, 40.0, 50.0]   # verification airspeeds (scenarios, comparisons)
# Airspeed grid of the deployment checks over the envelope (implementation-loop stability and margins, limit-cycle
# probes, training gates); a model is assembled for every airspeed of both lists.
envelope_airspeeds_ms: [30.0, 35.0, 40.0, 45.0, 50.0]
air_density_kgm3: 1.2      # rho [kg/m^3]
speed_of_sound_ms: 340.0   # used for the Mach number of the DLM
mach: 0.088                # DLM Mach number (30 m/s); the DLM tables are computed once at this Mach
