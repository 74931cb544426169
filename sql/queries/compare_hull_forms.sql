-- Hull forms and C_B bands compared: K', T' (output_error) and IMO overshoot angles [deg], mean/stddev/min/max
SELECT grouping, group_name, n_vessels, n_zigzags, cb_min, cb_max, n_kt_ok,
       K_prime_mean, K_prime_stddev, K_prime_min, K_prime_max,
       T_prime_mean, T_prime_stddev, T_prime_min, T_prime_max,
       n_zz10, os1_10_mean_deg, os1_10_stddev_deg, os1_10_min_deg, os1_10_max_deg,
       os2_10_mean_deg, os2_10_stddev_deg, os2_10_min_deg, os2_10_max_deg,
       n_zz20, os1_20_mean_deg, os1_20_stddev_deg, os1_20_min_deg, os1_20_max_deg
FROM hull_form_comparison
ORDER BY grouping DESC, cb_min, group_name;
