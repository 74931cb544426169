-- Hull forms and C_B bands compared: K', T' (output_error) mean/stddev and mean IMO overshoot angles [deg] (full spread: view hull_form_comparison)
SELECT grouping, group_name AS "group", n_vessels, n_zigzags, cb_min, cb_max,
       round(K_prime_mean, 3)    AS K_prime_mean,
       round(K_prime_stddev, 3)  AS K_prime_sd,
       round(T_prime_mean, 3)    AS T_prime_mean,
       round(T_prime_stddev, 3)  AS T_prime_sd,
       round(os1_10_mean_deg, 1) AS os1_10_deg,
       round(os2_10_mean_deg, 1) AS os2_10_deg,
       round(os1_20_mean_deg, 1) AS os1_20_deg,
       round(os1_20_max_deg, 1)  AS os1_20_max_deg
FROM hull_form_comparison
ORDER BY grouping DESC, cb_min, group_name;
